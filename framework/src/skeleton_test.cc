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

// The chest: appended as the last link with the last three coordinates, so that a state of the
// rigid torso is the same pose with a straight spine (StateForModel); it turns the neck, head and
// shoulders about the spine joint and leaves the pelvis and legs alone.
TEST(SkeletonBodyModel, TheChestBendsTheUpperBodyAndAStraightSpineIsTheRigidTorso) {
  BodyDimensions d;
  d.ankles = true;
  const KinematicSkeleton rigid(d);
  d.chest = true;
  const KinematicSkeleton chest(d);
  ASSERT_EQ(chest.links().size(), 13u);
  ASSERT_EQ(chest.StateSize(), 30);
  ASSERT_EQ(chest.chest_link(), 12);
  EXPECT_EQ(rigid.chest_link(), -1);
  EXPECT_EQ(chest.links()[12].parent, kTorso);
  EXPECT_EQ(chest.links()[12].dof_offset, 27);
  for (int l : {kHead, kLeftUpperArm, kRightUpperArm}) EXPECT_EQ(chest.links()[l].parent, 12);
  EXPECT_EQ(chest.links()[kLeftUpperLeg].parent, kTorso);
  EXPECT_EQ(chest.EndpointLink(kTorsoProximal), 12);
  EXPECT_EQ(TopologicalOrder(chest.links()).size(), 13u);
  EXPECT_TRUE(StateFitsModel(chest, 27));
  EXPECT_TRUE(StateFitsModel(chest, 30));
  EXPECT_FALSE(StateFitsModel(chest, 25));
  EXPECT_FALSE(StateFitsModel(rigid, 30));
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    State x(27);
    for (int i = 0; i < 27; ++i) x[i] = i < 3 ? 500 * u(rng) : u(rng);
    const State lifted = StateForModel(chest, x);
    ASSERT_EQ(lifted.size(), 30);
    EXPECT_EQ(StateForModel(rigid, x), x);
    const Endpoints a = rigid.ComputeEndpoints(x), b = chest.ComputeEndpoints(lifted);
    EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    const auto ta = rigid.ForwardKinematics(x), tb = chest.ForwardKinematics(lifted);
    for (int l = 0; l < 12; ++l) EXPECT_TRUE(ta[l].isApprox(tb[l], 1e-12)) << l;
  }
  // Upright, the chest bent forward by 0.3 rad (b < 0) and twisted by 0.2.
  State x = State::Zero(30);
  x.head<3>() << 0, 0, 1000;
  x[28] = -0.3;
  x[27] = 0.2;
  State unbent = x;
  unbent.tail<3>().setZero();
  const Endpoints straight = chest.ComputeEndpoints(unbent);
  const Endpoints bent = chest.ComputeEndpoints(x);
  const double above = d.torso_length - d.chest_height;
  const Eigen::Vector3d joint(0, 0, 1000 + d.chest_height);
  EXPECT_TRUE((bent.col(kTorsoProximal) - joint)
                  .isApprox(EulerZXYToMatrix(0.2, -0.3, 0) * Eigen::Vector3d(0, 0, above), 1e-9));
  EXPECT_GT(bent(1, kTorsoProximal), 0.25 * above);  // forward is +y
  for (int e : {kTorsoDistal, kLeftUpperLegProximal, kRightLowerLegDistal}) {
    EXPECT_LT((bent.col(e) - straight.col(e)).norm(), 1e-9) << EndpointName(e);
  }
  for (int e : {kLeftUpperArmProximal, kRightUpperArmProximal, kHeadDistal}) {
    EXPECT_NEAR((bent.col(e) - joint).norm(), (straight.col(e) - joint).norm(), 1e-9);
    EXPECT_GT((bent.col(e) - straight.col(e)).norm(), 30) << EndpointName(e);
  }
  // Its block is bounded (a spine does not turn round), and it must lie inside the torso.
  EXPECT_LT(chest.upper_limits()[27] - chest.lower_limits()[27], M_PI);
  d.chest_height = d.torso_length + 1;
  EXPECT_THROW(KinematicSkeleton{d}, std::invalid_argument);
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
