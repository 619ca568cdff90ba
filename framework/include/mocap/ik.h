// Inverse kinematics: the skeleton's dimensions and per-frame states that reproduce given
// HumanEva endpoints (e.g. from a mocap clip, bvh.h), so that real motion can drive the body
// models. The state fits are nonlinear least squares solved with Ceres (Levenberg-Marquardt,
// central numeric derivatives of BodyModel::ComputeEndpoints, joint limits as bounds).
#pragma once

#include <vector>

#include "mocap/body_model.h"
#include "mocap/skeleton.h"

namespace mocap {

// The skeleton's lengths and joint offsets measured from endpoints: the median over frames of
// each distance (HumanEva measures a subject once per sequence; the median ignores frames where
// markers slip). The model is left-right symmetric, so each side's length is the mean of the two
// sides. Shoulders and hips are expressed in a torso frame (origin pelvis, z towards the neck, x
// along the left-to-right hip line made orthogonal to z): shoulder_height is the shoulders' mean
// z, hip_drop minus the hips' mean z, the half widths half their x separation. foot_length and
// ankles are kept from `base`, as is any dimension without a finite measurement.
BodyDimensions FitDimensions(const std::vector<Endpoints>& frames, const BodyDimensions& base);

struct IkOptions {
  // Residual (mm) per rad of an angle's deviation from the start state. Weak on purpose: it only
  // decides the directions that the endpoints leave free (the head's twist, the upper arm's twist
  // at a straight elbow, the feet), keeping them at the previous frame's values. 0 turns it off.
  double angle_prior_mm_per_rad = 1.0;
  double translation_prior = 0.0;  // residual per mm of root translation deviation
  int max_iterations = 200;
  // FitSequence: a first frame whose rms residual exceeds this (mm) is solved again from
  // `restarts` further starts; so is a later frame whose rms also exceeds twice the previous one.
  double restart_rms_mm = 15.0;
  int restarts = 16;
  unsigned seed = 1;  // of the random restarts
};

struct IkResult {
  State state;
  double rms_mm = 0;  // sqrt(mean over the finite target endpoints of |model - target|^2)
  double max_mm = 0;  // the largest endpoint distance
};

// Least squares over the whole state: residuals ComputeEndpoints(x) - target for all endpoints
// (mm; NaN targets are skipped), bounds from the joint limits except full-turn angles (left free,
// wrapped into range afterwards), and the prior of `options` towards `initial`. `initial` is
// clamped into the limits first.
IkResult FitState(const BodyModel& model, const Endpoints& target, const State& initial,
                  const IkOptions& options = IkOptions());

// Frame by frame, each from the previous solution (moved by the pelvis' displacement). The first
// frame starts from a rough global alignment of `first_guess` (translation = pelvis, torso
// orientation from the pelvis-neck axis and the hip line, which fixes the yaw) and, when the fit
// is poor, from several more starts (the best is kept).
std::vector<IkResult> FitSequence(const BodyModel& model, const std::vector<Endpoints>& frames,
                                  const State& first_guess, const IkOptions& options = IkOptions());

}  // namespace mocap
