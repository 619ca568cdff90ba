#include "mocap/skeleton.h"

#include <gtest/gtest.h>

#include <random>

namespace mocap {
namespace {

TEST(SkeletonBodyModel, SizesOfBothModels) {
  BodyDimensions d;
  KinematicSkeleton hei(d);
  EXPECT_EQ(hei.links().size(), 10u);
  EXPECT_EQ(hei.StateSize(), 25);
  d.ankles = true;
  KinematicSkeleton heii(d);
  EXPECT_EQ(heii.links().size(), 12u);
  EXPECT_EQ(heii.StateSize(), 27);
  for (size_t i = 1; i < heii.links().size(); ++i)
    EXPECT_LT(heii.links()[i].parent, static_cast<int>(i));
}

TEST(SkeletonBodyModel, ForwardKinematicsOfKnownPoses) {
  BodyDimensions d;
  KinematicSkeleton m(d);
  State x = State::Zero(25);
  x.head<3>() << 100, 200, 1000;
  Endpoints e = m.ComputeEndpoints(x);
  // Upright: pelvis at the translation, neck straight above, left wrist below the left shoulder.
  EXPECT_TRUE(e.col(kTorsoDistal).isApprox(Eigen::Vector3d(100, 200, 1000)));
  EXPECT_TRUE(e.col(kTorsoProximal).isApprox(Eigen::Vector3d(100, 200, 1000 + d.torso_length)));
  EXPECT_TRUE(e.col(kLeftLowerArmDistal)
                  .isApprox(Eigen::Vector3d(
                      100 - d.shoulder_half_width, 200,
                      1000 + d.shoulder_height - d.upper_arm_length - d.lower_arm_length)));
  // Elbow flexed 90 degrees: the forearm points forward (+y).
  x[m.links()[kLeftLowerArm].dof_offset] = M_PI / 2;
  e = m.ComputeEndpoints(x);
  const Eigen::Vector3d forearm = e.col(kLeftLowerArmDistal) - e.col(kLeftLowerArmProximal);
  EXPECT_TRUE(forearm.isApprox(Eigen::Vector3d(0, d.lower_arm_length, 0), 1e-9));
  // Hip flexed 90 degrees: the thigh points forward; knee flexed: the shin swings back down.
  x[m.links()[kRightUpperLeg].dof_offset + 1] = M_PI / 2;
  x[m.links()[kRightLowerLeg].dof_offset] = M_PI / 2;
  e = m.ComputeEndpoints(x);
  const Eigen::Vector3d thigh = e.col(kRightUpperLegDistal) - e.col(kRightUpperLegProximal);
  const Eigen::Vector3d shin = e.col(kRightLowerLegDistal) - e.col(kRightLowerLegProximal);
  EXPECT_TRUE(thigh.isApprox(Eigen::Vector3d(0, d.upper_leg_length, 0), 1e-9));
  EXPECT_TRUE(shin.isApprox(Eigen::Vector3d(0, 0, -d.lower_leg_length), 1e-9));
  // A global yaw of 90 degrees turns the body's right (+x) to +y.
  State y = State::Zero(25);
  y[3] = M_PI / 2;
  e = m.ComputeEndpoints(y);
  EXPECT_NEAR(e(1, kRightUpperArmProximal), d.shoulder_half_width, 1e-9);
}

TEST(SkeletonBodyModel, LimbLengthsAreRigid) {
  BodyDimensions d;
  KinematicSkeleton m(d);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int k = 0; k < 20; ++k) {
    State x(25);
    for (int i = 0; i < 25; ++i) x[i] = u(rng) * (i < 3 ? 500 : 1);
    const Endpoints e = m.ComputeEndpoints(x);
    EXPECT_NEAR((e.col(kLeftLowerLegDistal) - e.col(kLeftLowerLegProximal)).norm(),
                d.lower_leg_length, 1e-9);
    EXPECT_NEAR((e.col(kRightUpperArmDistal) - e.col(kRightUpperArmProximal)).norm(),
                d.upper_arm_length, 1e-9);
    EXPECT_NEAR((e.col(kLeftUpperArmDistal) - e.col(kLeftLowerArmProximal)).norm(), 0, 1e-9);
  }
}

TEST(SkeletonBodyModel, ReflectIntoLimits) {
  BodyDimensions d;
  KinematicSkeleton m(d);
  State x = State::Zero(25);
  const int elbow = m.links()[kLeftLowerArm].dof_offset;
  const int hip = m.links()[kLeftUpperLeg].dof_offset + 1;  // flexion in [-30, 120] degrees
  x[elbow] = -0.3;                                          // below 0: mirrored to +0.3
  x[hip] = 130 * M_PI / 180;                                // above 120 degrees: mirrored to 110
  x[3] = M_PI + 0.5;                                        // the yaw wraps instead
  m.ReflectIntoLimits(&x);
  EXPECT_NEAR(x[elbow], 0.3, 1e-12);
  EXPECT_NEAR(x[hip], 110 * M_PI / 180, 1e-12);
  EXPECT_NEAR(x[3], -M_PI + 0.5, 1e-12);
  for (int i = 0; i < 25; ++i) {
    EXPECT_GE(x[i], m.lower_limits()[i]);
    EXPECT_LE(x[i], m.upper_limits()[i]);
  }
}

TEST(EulerZXY, RoundTrip) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.4, 1.4);
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector3d e(u(rng) * 2, u(rng), u(rng) * 2);
    const Eigen::Vector3d back = MatrixToEulerZXY(EulerZXYToMatrix(e[0], e[1], e[2]));
    EXPECT_TRUE(EulerZXYToMatrix(back[0], back[1], back[2])
                    .isApprox(EulerZXYToMatrix(e[0], e[1], e[2]), 1e-12));
  }
}

}  // namespace
}  // namespace mocap
