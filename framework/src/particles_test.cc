#include "mocap/particles.h"

#include <gtest/gtest.h>

#include "mocap/skeleton.h"

namespace mocap {
namespace {

TEST(SolveBeta, HitsTheSurvivalRate) {
  std::mt19937_64 rng(1);
  std::exponential_distribution<double> e(1.0);
  Eigen::VectorXd costs(200);
  for (int i = 0; i < costs.size(); ++i) costs[i] = 3.0 + e(rng);
  for (double alpha : {0.2, 0.5, 0.8}) {
    const double beta = SolveBeta(costs, alpha);
    EXPECT_GT(beta, 0);
    EXPECT_NEAR(SurvivalRate(AnnealedWeights(costs, beta)), alpha, 1e-4);
  }
  EXPECT_EQ(SolveBeta(Eigen::VectorXd::Constant(10, 2.0), 0.5), 0.0);  // no information: uniform
}

TEST(WeightedMean, AveragesRotationsAcrossTheWrap) {
  KinematicSkeleton model(BodyDimensions{});
  // Two samples with yaws +179 and -179 degrees: their mean is 180, not 0.
  State a = model.DefaultPose(), b = a;
  a[3] = M_PI - 0.01745;
  b[3] = -M_PI + 0.01745;
  a[0] = 0;
  b[0] = 100;
  const State mean = WeightedMean(model, {a, b}, Eigen::Vector2d(0.5, 0.5));
  EXPECT_NEAR(std::fabs(mean[3]), M_PI, 1e-6);
  EXPECT_NEAR(mean[0], 50, 1e-9);
}

// Samples on both sides of +-pi are close in heading: the model's covariance sees a spread of
// 0.02 rad, not of nearly 2 pi.
TEST(SampleCovariance, AHeadingAcrossPiIsNotAFullTurnWide) {
  KinematicSkeleton model(BodyDimensions{});
  const int heading = 3;
  ASSERT_TRUE(model.FullTurn(heading));
  ASSERT_FALSE(model.FullTurn(0));
  std::vector<State> s(4, model.DefaultPose());
  const double values[] = {M_PI - 0.01, -M_PI + 0.01, M_PI - 0.03, -M_PI + 0.03};
  for (int i = 0; i < 4; ++i) s[i][heading] = values[i];
  const double plain = SampleCovariance(s, heading, 1)(0, 0);
  const double wrapped = SampleCovariance(model, s, heading, 1)(0, 0);
  EXPECT_GT(plain, 10.0);
  EXPECT_NEAR(wrapped, (0.01 * 0.01 * 2 + 0.03 * 0.03 * 2) / 3, 1e-12);
  // Without a full turn in the block it is the plain covariance, bit for bit.
  EXPECT_EQ(SampleCovariance(model, s, 6, 3), SampleCovariance(s, 6, 3));
}

TEST(Diffuse, SampleCovarianceMatches) {
  std::mt19937_64 rng(2);
  Eigen::Matrix2d cov;
  cov << 4, 1.5, 1.5, 1;
  std::vector<State> s(20000, State::Zero(3));
  Diffuse(cov, 1, &s, rng);
  const Eigen::MatrixXd est = SampleCovariance(s, 1, 2);
  EXPECT_TRUE(est.isApprox(cov, 0.05)) << est;
  for (const State& x : s) EXPECT_EQ(x[0], 0.0);  // outside the block: untouched
}

TEST(DrawIndex, FollowsTheWeights) {
  std::mt19937_64 rng(3);
  Eigen::Vector3d w(0.1, 0.6, 0.3);
  std::vector<int> count(3, 0);
  for (int i = 0; i < 30000; ++i) ++count[DrawIndex(w, rng)];
  EXPECT_NEAR(count[1] / 30000.0, 0.6, 0.02);
  EXPECT_NEAR(count[0] / 30000.0, 0.1, 0.02);
}

// The keeper: a chest twist moves the shoulders but leaves the arms' and head's world orientation
// as they were; without it the arms swing with the chest. The legs (children of the torso, which
// is not chosen) are left alone, and a hinge (the forearm) follows its re-expressed parent.
TEST(OrientationKeeper, AChestTwistLeavesTheArmsPointingWhereTheyDid) {
  BodyDimensions d;
  d.chest = true;
  const KinematicSkeleton model(d);
  const int chest = model.chest_link();
  const OrientationKeeper keeper(model, {chest});
  ASSERT_EQ(keeper.kept().size(), 3u);  // head and both upper arms
  State before = model.DefaultPose();
  before[model.links()[kLeftUpperArm].dof_offset + 1] = 0.7;  // an arm raised forward
  before[model.links()[kRightLowerArm].dof_offset] = 1.2;
  State twisted = before;
  twisted[model.links()[chest].dof_offset] += 0.6;  // the chest turns 0.6 rad about the spine
  twisted[model.links()[chest].dof_offset + 1] += 0.2;
  State kept = twisted;
  keeper.Keep(model, OrientationKeeper::ParentFrames(model, before), &kept);
  const auto w0 = OrientationKeeper::WorldRotations(model, before);
  const auto w_twisted = OrientationKeeper::WorldRotations(model, twisted);
  const auto w_kept = OrientationKeeper::WorldRotations(model, kept);
  for (const int l : {kHead, kLeftUpperArm, kRightUpperArm, kLeftLowerArm, kRightLowerArm}) {
    EXPECT_LT((w_kept[l] - w0[l]).norm(), 1e-9) << model.links()[l].name;
    EXPECT_GT((w_twisted[l] - w0[l]).norm(), 0.3) << model.links()[l].name;
  }
  EXPECT_LT((w_kept[chest] - w_twisted[chest]).norm(), 1e-12);  // the chest's own move stays
  for (const int l : {kLeftUpperLeg, kRightLowerLeg}) {
    EXPECT_LT((w_kept[l] - w0[l]).norm(), 1e-12) << model.links()[l].name;
  }
  // The shoulders still move with the chest: only orientations are kept.
  const auto t0 = model.ForwardKinematics(before), t_kept = model.ForwardKinematics(kept);
  EXPECT_GT((t_kept[kLeftUpperArm].translation() - t0[kLeftUpperArm].translation()).norm(), 50);
  // Only the kept links' blocks change, and the hinge's not at all.
  for (int l = 0; l < static_cast<int>(model.links().size()); ++l) {
    const LinkInfo& info = model.links()[l];
    const bool is_kept = l == kHead || l == kLeftUpperArm || l == kRightUpperArm;
    const double change = (kept.segment(info.dof_offset, info.dof_count) -
                           twisted.segment(info.dof_offset, info.dof_count))
                              .norm();
    if (is_kept) {
      EXPECT_GT(change, 0.1) << info.name;
    } else {
      EXPECT_EQ(change, 0.0) << info.name;
    }
  }
  // Nothing chosen, nothing kept.
  EXPECT_TRUE(OrientationKeeper(model, {}).empty());
}

}  // namespace
}  // namespace mocap
