#include "mocap/metric.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mocap {
namespace {

double Err(const Endpoints& a, const Endpoints& b, int e) { return (a.col(e) - b.col(e)).norm(); }

// Averages the listed joint errors; a NaN (absent endpoint) is skipped.
double MeanOfFinite(const std::vector<double>& v) {
  double sum = 0;
  int n = 0;
  for (double x : v) {
    if (std::isfinite(x)) {
      sum += x;
      ++n;
    }
  }
  return n > 0 ? sum / n : std::nan("");
}

double MeanPair(double a, double b) {
  if (!std::isfinite(a)) return b;
  if (!std::isfinite(b)) return a;
  return 0.5 * (a + b);
}

}  // namespace

const char* JointName(int joint) {
  static const char* const kNames[kNumJoints] = {
      "thorax",      "pelvis",     "left_shoulder", "right_shoulder", "left_elbow",
      "right_elbow", "left_wrist", "right_wrist",   "left_hip",       "right_hip",
      "left_knee",   "right_knee", "left_ankle",    "right_ankle",    "head"};
  return joint >= 0 && joint < kNumJoints ? kNames[joint] : "?";
}

std::array<double, kNumJoints> JointErrors(const Endpoints& est, const Endpoints& gt) {
  auto e = [&](int i) { return Err(est, gt, i); };
  return {
      MeanPair(e(kTorsoProximal), e(kHeadProximal)),                 // thorax
      e(kTorsoDistal),                                               // pelvis
      e(kLeftUpperArmProximal),                                      // left shoulder
      e(kRightUpperArmProximal),                                     // right shoulder
      MeanPair(e(kLeftUpperArmDistal), e(kLeftLowerArmProximal)),    // left elbow
      MeanPair(e(kRightUpperArmDistal), e(kRightLowerArmProximal)),  // right elbow
      e(kLeftLowerArmDistal),                                        // left wrist
      e(kRightLowerArmDistal),                                       // right wrist
      e(kLeftUpperLegProximal),                                      // left hip
      e(kRightUpperLegProximal),                                     // right hip
      MeanPair(e(kLeftUpperLegDistal), e(kLeftLowerLegProximal)),    // left knee
      MeanPair(e(kRightUpperLegDistal), e(kRightLowerLegProximal)),  // right knee
      e(kLeftLowerLegDistal),                                        // left ankle
      e(kRightLowerLegDistal),                                       // right ankle
      e(kHeadDistal),                                                // head
  };
}

double AbsoluteError(const Endpoints& est, const Endpoints& gt) {
  const std::array<double, kNumJoints> j = JointErrors(est, gt);
  return MeanOfFinite(std::vector<double>(j.begin(), j.end()));
}

double RelativeError(const Endpoints& est, const Endpoints& gt) {
  Endpoints a = est.colwise() - est.col(kTorsoDistal);
  Endpoints b = gt.colwise() - gt.col(kTorsoDistal);
  auto e = [&](int i) { return Err(a, b, i); };
  return MeanOfFinite({
      MeanPair(e(kTorsoProximal), e(kHeadDistal)),  // thorax (error_rel.m pairs headDistal)
      e(kLeftUpperArmProximal), e(kRightUpperArmProximal),
      MeanPair(e(kLeftUpperArmDistal), e(kLeftLowerArmProximal)),
      MeanPair(e(kRightUpperArmDistal), e(kRightLowerArmProximal)), e(kLeftLowerArmDistal),
      e(kRightLowerArmDistal), e(kLeftUpperLegProximal), e(kRightUpperLegProximal),
      MeanPair(e(kLeftUpperLegDistal), e(kLeftLowerLegProximal)),
      MeanPair(e(kRightUpperLegDistal), e(kRightLowerLegProximal)), e(kLeftLowerLegDistal),
      e(kRightLowerLegDistal),
      e(kHeadProximal),  // "head" (error_rel.m scores headProximal)
  });
}

EndpointRegistration::EndpointRegistration(const BodyModel& model, const State& first_state,
                                           const Endpoints& first_truth)
    : model_(model) {
  const auto t = model.ForwardKinematics(first_state);
  for (int e = 0; e < kNumEndpoints; ++e) {
    local_.col(e) = t[model.EndpointLink(e)].inverse() * Eigen::Vector3d(first_truth.col(e));
  }
}

Endpoints EndpointRegistration::Apply(const State& x) const {
  const auto t = model_.ForwardKinematics(x);
  Endpoints out;
  for (int e = 0; e < kNumEndpoints; ++e) {
    out.col(e) = t[model_.EndpointLink(e)] * Eigen::Vector3d(local_.col(e));
  }
  return out;
}

ErrorStats Summarize(const std::vector<double>& values) {
  std::vector<double> v;
  for (double x : values) {
    if (std::isfinite(x)) v.push_back(x);
  }
  ErrorStats s;
  s.count = static_cast<int>(v.size());
  if (v.empty()) {
    s.mean = s.std = s.max = std::numeric_limits<double>::quiet_NaN();
    return s;
  }
  for (double x : v) s.mean += x;
  s.mean /= v.size();
  for (double x : v) s.std += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(s.std / v.size());
  s.max = *std::max_element(v.begin(), v.end());
  return s;
}

}  // namespace mocap
