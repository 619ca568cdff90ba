// The likelihood interface: scores a batch of poses against one frame's images.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/camera.h"
#include "mocap/observation.h"
#include "mocap/types.h"

namespace mocap {

// What is constant over a sequence.
struct SequenceInput {
  std::vector<Camera> cameras;
  std::vector<cv::Mat> backgrounds;  // 8-bit BGR, one per camera: the empty scene
  // Ignore masks (static props): empty, or one per camera, each empty (none) or CV_8U of the
  // camera's size, nonzero where the foreground is always 0 (ExtractForeground's `ignore`).
  std::vector<cv::Mat> masks;
};

// One frame of a multi-view sequence as the likelihood sees it.
struct FrameInput {
  int frame = 0;
  std::vector<cv::Mat> images;  // 8-bit BGR, one per camera, in SequenceInput's order
};

// Costs (negative log likelihoods up to a constant) of a batch of N poses.
struct CostBatch {
  Eigen::VectorXd total;  // N: the overall cost psi(X) (paper Eq. 3, mean over cameras)
  // N x L: the per-link conditional cost phi_l(X) (Eq. 7), raw (no torso augmentation; see
  // decomposition.h). Empty (0 columns) for likelihoods that do not decompose.
  Eigen::MatrixXd link;
};

// Observation features of one camera, for pictures and diagnostics.
struct ObservationView {
  cv::Mat foreground;               // CV_8U
  std::vector<Fragment> fragments;  // O^c, `link` = most probable label under the edge prior
  Eigen::VectorXd camera_weights;   // L: P(c|l) of this camera (Eq. 5); empty if not decomposed
  // The frame's directional distance transform of O^c, when the likelihood builds one (ocm);
  // width() == 0 otherwise. Shares the likelihood's values (no copy); valid for the frame.
  // Local refinements read their model->observation residuals from it.
  DirectionalDistanceTransform distance_transform;
};

class Likelihood {
 public:
  Likelihood() = default;
  Likelihood(const Likelihood&) = delete;
  Likelihood& operator=(const Likelihood&) = delete;
  virtual ~Likelihood();

  // Keeps what is constant over a sequence (cameras, backgrounds) and the body model, which
  // outlives the likelihood's use of it. Called once per sequence, before PrepareFrame.
  virtual void PrepareSequence(const SequenceInput& sequence, const BodyModel& model) = 0;
  // Extracts the frame's observations and everything that depends only on the frame and on the
  // prior estimate `prior` (X-bar, the prediction; paper §3.4). Called once per frame.
  virtual void PrepareFrame(const FrameInput& frame, const State& prior) = 0;
  // Recomputes, for the prepared frame, what depends on the prior pose (the edge prior of
  // Eq. 9 and the camera weights of Eq. 5) from a new X-bar, keeping the frame's observations.
  // A decomposed search may relabel the observation from its own intermediate estimate when
  // the body has moved far from the prediction (fast limbs: docs/method.md §5c). Returns false
  // when the likelihood has nothing that depends on the prior, or cannot update it (the
  // default). The overall cost psi (Eq. 3) does not depend on the prior; the per-link costs do.
  virtual bool UpdatePrior(const State& prior);
  // Scores `poses` (after PrepareFrame). Uses the cores it is given (TBB); the result does not
  // depend on the thread count. Fills both members of `out` when decomposable().
  virtual void Evaluate(const std::vector<State>& poses, CostBatch* out) const = 0;
  // Whether Evaluate fills per-link costs (known from the options, before any frame).
  virtual bool decomposable() const = 0;
  // Whether Observation(c).distance_transform is filled (known from the options, before any
  // frame): local refinements read their image residuals from it.
  virtual bool provides_distance_transforms() const { return false; }
  // Features of camera `c` of the prepared frame.
  virtual ObservationView Observation(int c) const = 0;
};

}  // namespace mocap
