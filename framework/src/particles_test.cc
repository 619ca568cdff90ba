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

}  // namespace
}  // namespace mocap
