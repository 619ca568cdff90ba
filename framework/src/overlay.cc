// Overlay pictures: the estimated model's contour over every camera of a frame.
#include "mocap/overlay.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mocap/io.h"
#include "mocap/render.h"
#include "mocap/sequence.h"

namespace mocap {

cv::Scalar LinkColour(int link) {
  static const cv::Scalar kColours[] = {{60, 60, 230},  {230, 230, 60},  {60, 200, 60},
                                        {40, 130, 40},  {230, 120, 60},  {160, 80, 40},
                                        {200, 60, 200}, {120, 40, 120},  {60, 200, 230},
                                        {40, 120, 160}, {200, 200, 200}, {120, 120, 120}};
  return kColours[link % 12];
}

void WriteOverlay(const std::string& path, const SequenceReader& seq, int frame,
                  const BodyModel& model, const State& estimate, const Endpoints* truth,
                  const Likelihood& likelihood) {
  Mesh mesh;
  model.PoseMesh(estimate, &mesh);
  std::vector<cv::Mat> tiles;
  for (size_t c = 0; c < seq.cameras().size(); ++c) {
    cv::Mat img = seq.Image(frame, static_cast<int>(c)).clone();
    const Camera& cam = seq.cameras()[c];
    // The observation: background darkened, observed edge fragments in black.
    const ObservationView obs = likelihood.Observation(static_cast<int>(c));
    if (!obs.foreground.empty()) {
      cv::Mat dim = img * 0.45;
      dim.copyTo(img, obs.foreground == 0);  // the background darkened: the foreground stands out
    }
    for (const Fragment& f : obs.fragments)
      img.at<cv::Vec3b>(cvRound(f.y), cvRound(f.x)) = cv::Vec3b(0, 0, 0);
    ContourOptions co;
    co.spacing_px = 1.0;
    for (const Fragment& f : SynthesizeContourFragments(mesh, cam, co)) {
      cv::circle(img, cv::Point(cvRound(f.x), cvRound(f.y)), 1, LinkColour(f.link), cv::FILLED);
    }
    if (truth != nullptr) {
      for (int e = 0; e < kNumEndpoints; ++e) {
        Eigen::Vector2d uv;
        if (cam.Project(truth->col(e), &uv)) {
          cv::circle(img, cv::Point(cvRound(uv.x()), cvRound(uv.y())), 3, {255, 255, 255}, 1);
        }
      }
    }
    cv::putText(img, cam.name + "  frame " + std::to_string(frame), {8, 20},
                cv::FONT_HERSHEY_SIMPLEX, 0.6, {255, 255, 255}, 2);
    tiles.push_back(img);
  }
  const int cols = std::min<int>(2, static_cast<int>(tiles.size()));
  const int rows = (static_cast<int>(tiles.size()) + cols - 1) / cols;
  cv::Mat canvas(rows * tiles[0].rows, cols * tiles[0].cols, CV_8UC3, cv::Scalar::all(0));
  for (size_t i = 0; i < tiles.size(); ++i) {
    tiles[i].copyTo(canvas(cv::Rect((i % cols) * tiles[0].cols, (i / cols) * tiles[0].rows,
                                    tiles[0].cols, tiles[0].rows)));
  }
  WriteImageFile(path, canvas);
}

}  // namespace mocap
