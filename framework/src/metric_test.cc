#include "mocap/metric.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace mocap {
namespace {

Endpoints RandomEndpoints(int seed) {
  srand(seed);
  return Endpoints::Random() * 500;
}

TEST(HumanEvaMetric, ZeroForIdenticalPoses) {
  const Endpoints e = RandomEndpoints(1);
  EXPECT_DOUBLE_EQ(AbsoluteError(e, e), 0.0);
  EXPECT_DOUBLE_EQ(RelativeError(e, e), 0.0);
}

TEST(HumanEvaMetric, HandComputedValues) {
  const Endpoints truth = RandomEndpoints(2);
  // A global shift of 30 mm along x: every joint is off by 30 mm; relative error is 0.
  Endpoints shifted = truth.colwise() + Eigen::Vector3d(30, 0, 0);
  EXPECT_NEAR(AbsoluteError(shifted, truth), 30.0, 1e-9);
  EXPECT_NEAR(RelativeError(shifted, truth), 0.0, 1e-9);
  // Only the left wrist off by 150 mm: one joint of 15 -> 10 mm.
  Endpoints wrist = truth;
  wrist(2, kLeftLowerArmDistal) += 150;
  EXPECT_NEAR(AbsoluteError(wrist, truth), 10.0, 1e-9);
  EXPECT_NEAR(RelativeError(wrist, truth), 150.0 / 14, 1e-9);
  // Only headProximal off by 60 mm: half of the thorax joint (30 mm) -> 2 mm absolute; in the
  // relative error (error_rel.m's quirk) headProximal is the whole "head" joint -> 60/14.
  Endpoints head = truth;
  head(0, kHeadProximal) += 60;
  EXPECT_NEAR(AbsoluteError(head, truth), 2.0, 1e-9);
  EXPECT_NEAR(RelativeError(head, truth), 60.0 / 14, 1e-9);
  // The pelvis off by 45 mm: absolute 3 mm; the relative error moves every other joint by 45.
  Endpoints pelvis = truth;
  pelvis(1, kTorsoDistal) += 45;
  EXPECT_NEAR(AbsoluteError(pelvis, truth), 3.0, 1e-9);
  EXPECT_NEAR(RelativeError(pelvis, truth), 45.0, 1e-9);
}

TEST(HumanEvaMetric, SkipsAbsentEndpoints) {
  const Endpoints truth = RandomEndpoints(3);
  Endpoints est = truth;
  est(0, kHeadDistal) = std::nan("");
  est(2, kLeftLowerArmDistal) += 140;  // 1 of the 14 remaining joints
  EXPECT_NEAR(AbsoluteError(est, truth), 10.0, 1e-9);
}

// Each joint takes the error of its own endpoints: moving one endpoint moves only its joint
// (by the whole error, or by half where the joint is the mean of two endpoints), and the
// absolute error is the mean over the joints.
TEST(HumanEvaMetric, JointErrorsNameAndLocateTheOffJoint) {
  const Endpoints truth = RandomEndpoints(4);
  Endpoints est = truth;
  est(1, kRightLowerArmDistal) += 90;   // right wrist
  est(0, kLeftLowerLegProximal) += 40;  // half of the left knee
  est(2, kHeadDistal) = std::nan("");   // head absent
  const std::array<double, kNumJoints> j = JointErrors(est, truth);
  for (int k = 0; k < kNumJoints; ++k) {
    const std::string name = JointName(k);
    SCOPED_TRACE(name);
    if (name == "right_wrist") {
      EXPECT_NEAR(j[k], 90.0, 1e-9);
    } else if (name == "left_knee") {
      EXPECT_NEAR(j[k], 20.0, 1e-9);
    } else if (name == "head") {
      EXPECT_TRUE(std::isnan(j[k]));
    } else {
      EXPECT_NEAR(j[k], 0.0, 1e-9);
    }
  }
  EXPECT_NEAR(AbsoluteError(est, truth), 110.0 / 14, 1e-9);
  EXPECT_STREQ(JointName(0), "thorax");
  EXPECT_STREQ(JointName(kNumJoints - 1), "head");
}

TEST(ErrorStats, MeanStdMax) {
  const ErrorStats s = Summarize({10, 20, 30, 40});
  EXPECT_DOUBLE_EQ(s.mean, 25);
  EXPECT_NEAR(s.std, std::sqrt(125.0), 1e-12);
  EXPECT_DOUBLE_EQ(s.max, 40);
}

// A frame whose error cannot be computed (its true pelvis absent: NaN relative error) is left
// out of the run's figures instead of making them NaN (null in summary.json).
TEST(ErrorStats, FramesWithoutAnErrorAreLeftOutAndCounted) {
  const ErrorStats s = Summarize({10, std::nan(""), 30});
  EXPECT_DOUBLE_EQ(s.mean, 20);
  EXPECT_DOUBLE_EQ(s.max, 30);
  EXPECT_EQ(s.count, 2);
  const ErrorStats none = Summarize({std::nan("")});
  EXPECT_EQ(none.count, 0);
  EXPECT_TRUE(std::isnan(none.mean));
}

}  // namespace
}  // namespace mocap
