// The on-disk multi-view sequence layout (modelled on HumanEva) with a reader and a writer.
//
//   SEQ/sequence.json                  header: fps, frame_count, cameras, model, image_format
//   SEQ/calibration/<camera>.cal       HumanEva .cal (see camera.h)
//   SEQ/background/<camera>.png        the empty scene as seen by the camera
//   SEQ/masks/<camera>.png             optional: 255 where the scene is never the person
//                                      (static props; 8-bit grey, the image size)
//   SEQ/images/<camera>/<frame:05>.png frame images, frames numbered from 0
//   SEQ/ground_truth/endpoints.csv     frame, then the 20 HumanEva endpoints x,y,z (mm)
//   SEQ/ground_truth/states.csv        frame, then the generating model's state vector
//
// Every error names the file (and frame) that is missing or malformed. Beyond the format, the
// reader checks meaning: each calibration passes CheckCalibration (camera.h); ground-truth values
// are finite and bounded (kMaxGroundTruthMm, kMaxStateMagnitude; an endpoint coordinate may be
// nan, meaning absent); the subject of frame 0 (the ground-truth pelvis) is in front of every
// camera and projects within kSubjectViewMargin image sizes of its image.
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/camera.h"

namespace mocap {

// Ground-truth endpoints beyond 1 km from the origin are not a capture volume but garbage.
constexpr double kMaxGroundTruthMm = 1e6;
// Every state coordinate, positions (mm) and angles (rad) alike: 1 km, or ~160000 turns.
constexpr double kMaxStateMagnitude = 1e6;
// How far outside its image (in image sizes) the frame-0 subject may project in each camera.
constexpr double kSubjectViewMargin = 3.0;

struct SequenceHeader {
  std::string name;
  double fps = 60.0;
  int frame_count = 0;
  std::vector<std::string> camera_names;
  int width = 656, height = 490;
  nlohmann::json model;  // {"type": ..., "options": {...}} of the generating model
  std::string image_format = "png";
  nlohmann::json extra;  // free-form provenance (synth options, seed, ...)
};

// Where a SequenceReader gets its pictures when the sequence is not in this layout (HumanEva's
// own layout, humaneva.h). Frame and camera indices are checked by the reader before the call.
class SequenceSource {
 public:
  SequenceSource() = default;
  SequenceSource(const SequenceSource&) = delete;
  SequenceSource& operator=(const SequenceSource&) = delete;
  virtual ~SequenceSource();
  // 8-bit BGR images of the header's size; throw std::runtime_error naming the file.
  virtual cv::Mat Image(int frame, int camera) const = 0;
  virtual cv::Mat Background(int camera) const = 0;
};

class SequenceReader {
 public:
  // Reads and checks the header, calibrations and ground truth (see above); images are read
  // lazily. Throws std::runtime_error naming the file, and the camera, line or frame.
  explicit SequenceReader(const std::string& dir);
  // A sequence in another layout: header, cameras and ground truth as given (endpoints and
  // states: frame_count entries or none), pictures from `source`. `dir` names it in errors.
  SequenceReader(std::string dir, SequenceHeader header, std::vector<Camera> cameras,
                 std::vector<Endpoints> endpoints, std::vector<State> states,
                 std::shared_ptr<const SequenceSource> source);

  const SequenceHeader& header() const { return header_; }
  const std::vector<Camera>& cameras() const { return cameras_; }
  const std::string& dir() const { return dir_; }
  // 8-bit BGR images; throw std::runtime_error naming the file and frame if unreadable.
  cv::Mat Image(int frame, int camera) const;
  cv::Mat Background(int camera) const;
  // The camera's ignore mask, CV_8U with 255 where masks/<camera>.png is >= 128 and 0 elsewhere
  // (ExtractForeground's `ignore`), or an empty Mat when the file is absent. Throws
  // std::runtime_error naming the file if it is unreadable or not the image size.
  cv::Mat Mask(int camera) const;
  // Every camera, in camera order: the images of one frame, the backgrounds, the masks.
  std::vector<cv::Mat> Images(int frame) const;
  std::vector<cv::Mat> Backgrounds() const;
  std::vector<cv::Mat> Masks() const;
  // Ground truth, frame_count entries (empty vectors when the files are absent).
  const std::vector<Endpoints>& endpoints() const { return endpoints_; }
  const std::vector<State>& states() const { return states_; }
  bool has_ground_truth() const { return !endpoints_.empty(); }

 private:
  void CheckSubjectInView() const;

  std::string dir_;
  SequenceHeader header_;
  std::vector<Camera> cameras_;
  std::vector<Endpoints> endpoints_;
  std::vector<State> states_;
  std::shared_ptr<const SequenceSource> source_;  // null: this layout's files
};

// Writes a sequence. Files are written atomically; `Finish` writes the header last, so a folder
// without sequence.json is never mistaken for a complete sequence.
class SequenceWriter {
 public:
  SequenceWriter(const std::string& dir, SequenceHeader header, std::vector<Camera> cameras);
  void WriteBackground(int camera, const cv::Mat& bgr);
  void WriteImage(int frame, int camera, const cv::Mat& bgr);  // thread-safe across frames
  void SetGroundTruth(std::vector<Endpoints> endpoints, std::vector<State> states);
  void Finish();

  static std::string ImagePath(const std::string& dir, const std::string& camera, int frame,
                               const std::string& format);

 private:
  std::string dir_;
  SequenceHeader header_;
  std::vector<Camera> cameras_;
  std::vector<Endpoints> endpoints_;
  std::vector<State> states_;
};

// Writes an image (PNG, JPEG, ... by the extension) through a temporary file and a rename; throws
// std::runtime_error naming `path` once and why (cv::imwrite's error or its refusal).
void WriteImageFile(const std::string& path, const cv::Mat& bgr);

}  // namespace mocap
