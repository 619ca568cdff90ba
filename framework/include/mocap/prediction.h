// Prediction: the prior pose X-bar of each frame (paper §3.4), from the estimates of the frames
// before. It is where every search starts, and the pose from which the likelihood's edge prior
// (Eq. 9) is computed. A component of the tracker of its own, so that better motion models
// (learned priors, a Kalman filter) are one more class, not an edit of the tracking loop.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/config.h"

namespace mocap {

class Prediction {
 public:
  Prediction() = default;
  Prediction(const Prediction&) = delete;
  Prediction& operator=(const Prediction&) = delete;
  virtual ~Prediction();

  // Forgets the history: the next frame is predicted from `initial` alone.
  virtual void Reset(const State& initial) = 0;
  // X-bar of the next frame, reflected into the model's limits.
  virtual State Predict(const BodyModel& model) const = 0;
  // Records the estimate of the frame just tracked.
  virtual void Update(const State& estimate) = 0;
  // Every pose the next frame may start from, Predict's first: one for a single motion model,
  // one per component for a "mixture" (a search may spread its first layer over them all).
  virtual std::vector<State> Hypotheses(const BodyModel& model) const { return {Predict(model)}; }
};

// "constant_position": X-bar_t = X_{t-1} (the paper's choice).
// "constant_velocity": X-bar_t = 2 X_{t-1} - X_{t-2} (X_{-1} = X_0 at the start).
// "damped_velocity": X-bar_t = X_{t-1} + damping (X_{t-1} - X_{t-2}), damping in [0, 1]
//   (option "damping", 0.5): between the two, so that an overshoot of the last estimate is not
//   doubled into the next prediction.
// Both velocity predictions take "links": a list of link names whose blocks are extrapolated;
//   every other block is predicted at its last position (e.g. ["torso"]: the body's heading and
//   translation carry on, the limbs, which reverse within a punch, do not).
// "mixture": {"type": "mixture", "of": [block, block, ...]}, several of the above at once.
//   Predict is the first's (the edge prior's pose and a refinement's temporal centre);
//   Hypotheses gives each one's, so that an annealing search draws its first layer around all
//   of them in turn: on a motion that now carries on and now reverses (a boxer's turns), one
//   hypothesis is near wherever the body went.
const std::vector<std::string>& PredictionTypes();

// Reads a `prediction` block {"type": ...}; errors name the block's JSON pointer. With the model,
// the link names of "links" are checked too (otherwise at the first Predict).
std::unique_ptr<Prediction> CreatePrediction(const ConfigNode& block,
                                             const BodyModel* model = nullptr);

}  // namespace mocap
