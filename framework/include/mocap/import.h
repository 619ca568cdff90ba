// `mocap import`: a user's own multi-camera recording (videos or image folders, a calibration
// from another tool) turned into the sequence layout of sequence.h. docs/import.md has the spec
// with an example.
//
// The steps, each a function below so that tests reach them directly:
//   1. the calibration file(s), read into Cameras in the *file's* world units and axes
//      (ReadOpenCvCalibration, ReadEasyMocapCalibration, ReadHumanEvaCalibration);
//   2. the world conversion to ours (mm, z up): ConvertWorld;
//   3. frames decoded sequentially and counted by decoding (a video's header may claim more);
//   4. backgrounds as per-pixel medians (MedianImage);
//   5. a check picture per camera, the world axes and floor grid drawn with the converted camera
//      (CheckPictureGeometry, DrawCheckPicture);
//   6. everything written into a private sibling folder and renamed into place (ImportSequence).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "mocap/camera.h"
#include "mocap/config.h"

namespace mocap {

// ---- 1. Calibration files ---------------------------------------------------------------------
//
// Each reader returns the cameras in file order, in the file's world units and axes (convert
// with ConvertWorld), with width/height 0 when the file does not give the image size. Intrinsics
// follow OpenCV: K = [fx s cx; 0 fy cy; 0 0 1] becomes fc = (fx, fy), cc = (cx, cy),
// alpha_c = s / fx; distortion (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx, ty]]]]) becomes
// kc = (k1, k2, p1, p2, k3) (4, 5, 8, 12 or 14 coefficients; k4.. must be 0: our model has no
// rational or thin-prism terms). Extrinsics are world -> camera, Xc = R X + T.
//
// Every error is a std::runtime_error "FILE: camera NAME: key KEY: what" (cv::FileStorage's own
// parse errors included, as "FILE: cannot parse ...: line N: what"). The readers check what
// makes a camera meaningless on its own (R a rotation, K upper triangular with K(2,2) = 1,
// finite numbers); the rest (CheckCalibration) is checked after the conversion, once the image
// size is known.

// An OpenCV cv::FileStorage file (YAML, XML or JSON, by its content), all cameras in one file,
// in one of three layouts:
//   - a sequence `cameras:` of maps, each with `name` (string) and the keys below;
//   - top-level maps named by the camera (`C1: {...}`; any top-level map holding one of the
//     intrinsic keys is a camera);
//   - the keys below at the top level: one camera named after the file's stem.
// Per camera (first spelling found wins; matrices as !!opencv-matrix or plain number lists):
//   intrinsics   `camera_matrix` | `K` | `intrinsic` | `intrinsics`        3x3
//   distortion   `distortion_coefficients` | `dist` | `D` | `dist_coeffs`  optional, 4..14 values
//   rotation     `rvec` | `rotation_vector` (Rodrigues, 3 values)  or  `R` | `rotation` (3x3;
//                3 values there are read as a Rodrigues vector too)
//   translation  `tvec` | `translation_vector` | `T` | `t` | `translation` (3 values)
//   image size   `image_width` + `image_height`, or `image_size` ([width, height]); optional
std::vector<Camera> ReadOpenCvCalibration(const std::string& path);

// EasyMocap's pair: intri.yml with `names` (a list of camera names), `K_<name>` and
// `dist_<name>` (optional `H_<name>`, `W_<name>`: image height, width), and extri.yml with
// `Rot_<name>` (3x3) or `R_<name>` (a Rodrigues vector; when both are given they must agree)
// and `T_<name>`. EasyMocap works in metres (say units "m" in the conversion).
std::vector<Camera> ReadEasyMocapCalibration(const std::string& intri_path,
                                             const std::string& extri_path);

// HumanEva .cal files, one per camera (ReadCalFile: world in mm, its own axes), named by the
// pairs' first element, of the image size given.
std::vector<Camera> ReadHumanEvaCalibration(
    const std::vector<std::pair<std::string, std::string>>& camera_files, int width, int height);

// ---- 2. World conversion ----------------------------------------------------------------------

// How the calibration's world maps to ours (mm, z up). With s the unit's size in mm (mm 1, cm 10,
// m 1000) and M the rotation taking the file's up axis to +z (det M = +1; see UpAxisRotation),
// a file point X becomes ours X' = s M X - origin_mm, and a camera (R, T) becomes
//   R' = R M^T,   T' = s T + R M^T origin_mm,
// so that R' X' + T' = s (R X + T): camera coordinates only scale, and every projection is
// unchanged (the intrinsics are untouched).
struct WorldConversion {
  std::string units = "mm";  // "mm", "cm" or "m"
  std::string up = "+z";     // the file's up axis: "+z", "-z", "+y", "-y", "+x" or "-x"
  Eigen::Vector3d origin_mm = Eigen::Vector3d::Zero();  // our origin in the converted world, mm
};

// The size of one unit in mm; std::invalid_argument for an unknown unit.
double UnitScaleMm(const std::string& units);
// M: +z identity; -z a half turn about x, (x, y, z) -> (x, -y, -z); +y a quarter turn about x,
// (x, y, z) -> (x, -z, y); -y (x, y, z) -> (x, z, -y); +x a quarter turn about y,
// (x, y, z) -> (-z, y, x); -x (x, y, z) -> (z, y, -x). std::invalid_argument for another `up`.
Eigen::Matrix3d UpAxisRotation(const std::string& up);
// A file world point in our world, mm: s M X - origin_mm.
Eigen::Vector3d ConvertPoint(const WorldConversion& conversion, const Eigen::Vector3d& file_point);
// The camera in our world (see above); intrinsics, name and size unchanged.
Camera ConvertWorld(const WorldConversion& conversion, const Camera& file_camera);

// ---- 4. Backgrounds ---------------------------------------------------------------------------

// The per-pixel (and per-channel) median of 8-bit images of one size and type (the upper median
// for an even count). Throws std::invalid_argument when empty or the images differ.
cv::Mat MedianImage(const std::vector<cv::Mat>& images);
// `samples` indices spread evenly over [0, count): round(i (count - 1) / (samples - 1)), all of
// them when count <= samples.
std::vector<int> EvenlySpaced(int count, int samples);

// ---- 5. Check pictures ------------------------------------------------------------------------

struct CheckPictureOptions {
  double axis_mm = 500.0;          // length of the drawn x, y, z axes
  double grid_spacing_mm = 500.0;  // floor grid lines on z = 0 ...
  double grid_extent_mm = 3000.0;  // ... from -extent to +extent in x and y around the origin
};

// What a check picture draws, in pixels of the camera (pixel (0, 0) the centre of the top-left
// pixel). Polylines are the world segments sampled finely enough to follow the distortion,
// split where a piece is behind the camera or beyond the image's field of view, and clipped to
// the image.
struct CheckPictureGeometry {
  std::optional<Eigen::Vector2d> origin;              // unset: behind the camera
  std::optional<Eigen::Vector2d> axis_tips[3];        // x, y, z axis ends
  std::vector<std::vector<Eigen::Vector2d>> axes[3];  // drawn pieces of each axis
  std::vector<std::vector<Eigen::Vector2d>> grid;     // drawn pieces of the floor grid
};
CheckPictureGeometry ComputeCheckPicture(const Camera& camera,
                                         const CheckPictureOptions& options = {});
// `frame` (8-bit BGR of the camera's size) with the floor grid (yellow), the axes x red, y green,
// z blue, and the origin (a white ring).
cv::Mat DrawCheckPicture(const cv::Mat& frame, const Camera& camera,
                         const CheckPictureOptions& options = {});

// ---- The import spec (JSON) -------------------------------------------------------------------

struct CalibrationSpec {
  std::string format;                                      // "opencv", "easymocap" or "humaneva"
  std::string file;                                        // opencv
  std::string intri, extri;                                // easymocap
  std::vector<std::pair<std::string, std::string>> files;  // humaneva: camera, .cal file
  std::string pointer = "/calibration";                    // for errors
};

struct ImportCameraSpec {
  std::string name;
  std::string video;       // a video file, or
  std::string images;      // a folder of images (png, jpg, jpeg, bmp, tif, tiff; by name)
  std::string background;  // optional: a video, an image folder or one image of the empty scene
  std::string pointer;     // "/cameras/<i>", for errors
};

struct ImportSpec {
  std::string name;
  // The recording's frame rate, Hz (0: the videos' CAP_PROP_FPS); the sequence's is fps / step.
  double fps = 0.0;
  CalibrationSpec calibration;
  WorldConversion world;
  std::vector<ImportCameraSpec> cameras;
  int first = 0;   // first source frame imported
  int count = -1;  // frames imported; -1: all that decode
  int step = 1;    // every step-th source frame
  int background_samples = 25;
};

// Reads a spec (the keys of docs/import.md; unknown keys are errors). Relative paths resolve
// against `base_dir`. Throws ConfigError at the offending JSON pointer ("/world/up: must be one
// of ...").
ImportSpec ReadImportSpec(const Json& spec, const std::string& base_dir,
                          const std::string& default_name);
// The same from a file (paths relative to its folder, name defaulting to its stem); errors
// start with the file name.
ImportSpec ReadImportSpecFile(const std::string& path);

// ---- 6. The import ----------------------------------------------------------------------------

struct ImportOptions {
  bool force = false;  // replace an existing sequence that an earlier import made (never else)
  bool quiet = false;  // no log lines
  // Called while decoding: the camera and how many of its frames are written so far.
  std::function<void(const std::string& camera, int written)> progress;
};

struct ImportResult {
  std::string dir;  // the sequence folder
  int frame_count = 0;
  std::vector<std::string> cameras;
  std::vector<std::string> check_pictures;  // dir/check/<camera>.png
  Json provenance;                          // what the header's extra["import"] holds
};

// Imports the recording of `spec` into the sequence folder `out_dir`: reads and converts the
// calibration, decodes each camera's frames (first, first + step, ... while they decode; the
// sequence has the fewest any camera gives), writes backgrounds, check pictures and the header
// with extra["import"] (sources, units, up, frames claimed and decoded per camera, background
// sources). Works in a private sibling folder renamed into place at the end, so `out_dir` is
// complete or untouched. `out_dir` must not exist, be empty, or (with `force`) hold a sequence
// an earlier import made. Throws std::runtime_error naming the file, camera or JSON pointer.
ImportResult ImportSequence(const ImportSpec& spec, const std::string& out_dir,
                            const ImportOptions& options = {});

}  // namespace mocap
