// The HumanEva error metric (docs/method.md §6; Sigal et al. IJCV 2010, error.m / error_rel.m).
#pragma once

#include <array>
#include <vector>

#include "mocap/body_model.h"

namespace mocap {

// Mean over the 15 virtual joints of the Euclidean error between the estimated and true
// endpoints, mm. Joints from endpoint errors e: thorax = mean(e torsoProx, e headProx); pelvis =
// e torsoDist; shoulder = e upperArmProx; elbow = mean(e upperArmDist, e lowerArmProx); wrist =
// e lowerLegDist; hip = e upperLegProx; knee = mean(e upperLegDist, e lowerLegProx); ankle =
// e lowerLegDist; head = e headDist. NaN endpoints (absent) are skipped.
// This is the project's metric (summary.json, frames.jsonl). humaneva::OfficialError
// (humaneva.h) is error.m exactly; the two differ only in that error.m drops a pair joint whose
// errors are all exactly 0, which this one counts as 0 mm.
double AbsoluteError(const Endpoints& estimate, const Endpoints& truth);

// The 15 virtual joints of AbsoluteError, in its order, and their names ("thorax", "pelvis",
// "left_shoulder", ..., "head"), as results files and `mocap report` spell them.
constexpr int kNumJoints = 15;
const char* JointName(int joint);
// Each joint's error (mm) as AbsoluteError defines it; NaN where its endpoints are absent.
// AbsoluteError is the mean of the finite ones.
std::array<double, kNumJoints> JointErrors(const Endpoints& estimate, const Endpoints& truth);

// error_rel.m: both poses translated so that their own torsoDistal (pelvis) is at the origin,
// then the same average without the pelvis (14 joints). Quirk kept from the reference: the
// thorax pairs with headDistal and "head" scores headProximal.
double RelativeError(const Endpoints& estimate, const Endpoints& truth);

// Registration of the ground-truth endpoints to the model at the first frame (paper §4):
// q_e = T_link(e)(X_1)^-1 p_e, then p_e(t) = T_link(e)(X_t) q_e.
class EndpointRegistration {
 public:
  EndpointRegistration(const BodyModel& model, const State& first_state,
                       const Endpoints& first_truth);
  Endpoints Apply(const State& x) const;

 private:
  const BodyModel& model_;
  Eigen::Matrix<double, 3, kNumEndpoints> local_;
};

// Mean, standard deviation and maximum over the finite values: a frame whose error cannot be
// computed (NaN, e.g. its true pelvis is absent for the relative error) is left out, not allowed
// to make the whole run's figure NaN. `count` is the number of values summarized; with none,
// mean, std and max are NaN.
struct ErrorStats {
  double mean = 0, std = 0, max = 0;
  int count = 0;
};
ErrorStats Summarize(const std::vector<double>& values);

}  // namespace mocap
