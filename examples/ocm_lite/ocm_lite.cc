// ocm_lite: a small edge-distance likelihood, built out of tree against the installed mocap SDK
// (see CMakeLists.txt). Not decomposed, no orientations: a plain chamfer cost.
//
// Per frame and camera: the foreground is where the image differs from the background by more
// than `threshold`; its outline (Canny) gives the observed edges, and a distance transform the
// distance of every pixel to the nearest one. A pose costs the mean, over cameras, of the mean
// distance (truncated at `max_distance_px`, divided by it) at the model's visible contour
// fragments (render.h). Poses are evaluated in parallel with TBB; the result does not depend on
// the thread count.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "mocap/likelihood.h"
#include "mocap/plugin.h"
#include "mocap/render.h"

namespace {

using mocap::State;

class OcmLite final : public mocap::Likelihood {
 public:
  explicit OcmLite(const mocap::ConfigNode& node) {
    mocap::ConfigReader r(node);
    threshold_ = r.Int("threshold", 30, 1, 255);
    max_distance_ = r.Double("max_distance_px", 20, 1, 1000);
    contours_.spacing_px = r.Double("spacing_px", 3, 0.5, 100);
    r.Finish();
  }

  // Cameras and backgrounds are the same for the whole sequence.
  void PrepareSequence(const mocap::SequenceInput& sequence,
                       const mocap::BodyModel& model) override {
    model_ = &model;
    cameras_ = sequence.cameras;
    backgrounds_ = sequence.backgrounds;
  }

  void PrepareFrame(const mocap::FrameInput& frame, const State& prior) override {
    foreground_.assign(frame.images.size(), cv::Mat());
    distance_.assign(frame.images.size(), cv::Mat());
    for (size_t c = 0; c < frame.images.size(); ++c) {
      cv::Mat diff, gray, edges;
      cv::absdiff(frame.images[c], backgrounds_[c], diff);
      cv::cvtColor(diff, gray, cv::COLOR_BGR2GRAY);
      cv::threshold(gray, foreground_[c], threshold_, 255, cv::THRESH_BINARY);
      cv::morphologyEx(foreground_[c], foreground_[c], cv::MORPH_OPEN,
                       cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
      cv::Canny(foreground_[c], edges, 50, 150);
      cv::distanceTransform(255 - edges, distance_[c], cv::DIST_L2, 3);  // CV_32F, px
    }
  }

  void Evaluate(const std::vector<State>& poses, mocap::CostBatch* out) const override {
    out->total.resize(static_cast<Eigen::Index>(poses.size()));
    out->link.resize(0, 0);
    tbb::parallel_for(size_t(0), poses.size(),
                      [&](size_t i) { out->total[static_cast<Eigen::Index>(i)] = Cost(poses[i]); });
  }

  bool decomposable() const override { return false; }

  mocap::ObservationView Observation(int c) const override {
    mocap::ObservationView view;
    view.foreground = foreground_[c];
    return view;
  }

 private:
  double Cost(const State& x) const {
    mocap::Mesh mesh;  // PoseMesh copies the topology in
    model_->PoseMesh(x, &mesh);
    double sum = 0;
    for (size_t c = 0; c < cameras_.size(); ++c) {
      const auto fragments = mocap::SynthesizeContourFragments(mesh, cameras_[c], contours_);
      if (fragments.empty()) {  // the body is out of view: the worst cost
        sum += 1.0;
        continue;
      }
      double d = 0;
      for (const auto& f : fragments) {
        const int u = std::clamp(static_cast<int>(f.x + 0.5f), 0, distance_[c].cols - 1);
        const int v = std::clamp(static_cast<int>(f.y + 0.5f), 0, distance_[c].rows - 1);
        d += std::min<double>(distance_[c].at<float>(v, u), max_distance_);
      }
      sum += d / (static_cast<double>(fragments.size()) * max_distance_);
    }
    return cameras_.empty() ? 0.0 : sum / static_cast<double>(cameras_.size());
  }

  int threshold_;
  double max_distance_;
  mocap::ContourOptions contours_;
  const mocap::BodyModel* model_ = nullptr;
  std::vector<mocap::Camera> cameras_;
  std::vector<cv::Mat> backgrounds_, foreground_, distance_;
};

}  // namespace

MOCAP_DEFINE_PLUGIN("likelihood", Likelihood, OcmLite, "ocm_lite",
                    "Edge distance (chamfer, no orientations) to the foreground's outline; an "
                    "out-of-tree example",
                    "threshold (30): grey-level difference from the background that is foreground\n"
                    "max_distance_px (20): distances are truncated here\n"
                    "spacing_px (3): model contour sampling step")
