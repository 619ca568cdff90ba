#include "mocap/edge_prior.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "mocap/observation.h"

namespace mocap {
namespace {

// Model fragments of three links along three vertical lines at x = 50, 150, 250; observations
// scattered near them.
std::vector<Fragment> ModelFragments(bool with_link2 = true) {
  std::vector<Fragment> m;
  for (int link = 0; link < 3; ++link) {
    if (link == 2 && !with_link2) continue;
    for (int y = 0; y < 100; y += 2)
      m.push_back({50.f + 100.f * link, float(y), float(M_PI / 2), link});
  }
  return m;
}

std::vector<Fragment> Observations(int seed, bool with_link2 = true) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0.f, 3.f);
  std::vector<Fragment> o;
  for (int k = 0; k < 150; ++k) {
    const int link = k % 3;
    if (link == 2 && !with_link2) continue;
    o.push_back({50.f + 100.f * link + g(rng), float(k % 100), float(M_PI / 2), -1});
  }
  return o;
}

TEST(EdgePrior, DistributionsSumToOne) {
  const EdgePrior p = ComputeEdgePrior(Observations(1), ModelFragments(), 4, 9.5, 15.0);
  // P(l|o) over l, and P(x|l,c) over x (Eq. 4).
  for (int i = 0; i < p.label_prob.rows(); ++i) EXPECT_NEAR(p.label_prob.row(i).sum(), 1.0, 1e-12);
  for (int l = 0; l < 4; ++l) EXPECT_NEAR(p.weights.row(l).sum(), 1.0, 1e-12);
  // P(c|l) over c (Eq. 5).
  const Eigen::MatrixXd pc = CameraWeights(
      {p, ComputeEdgePrior(Observations(2), ModelFragments(false), 4, 9.5, 15.0)}, false);
  for (int l = 0; l < 4; ++l) EXPECT_NEAR(pc.row(l).sum(), 1.0, 1e-12);
}

TEST(EdgePrior, TemperatureLimits) {
  const auto obs = Observations(3);
  const auto model = ModelFragments();
  // T -> infinity: uniform over the links.
  const EdgePrior hot = ComputeEdgePrior(obs, model, 3, 9.5, 1e9);
  EXPECT_NEAR(hot.label_prob.maxCoeff(), 1.0 / 3, 1e-6);
  EXPECT_NEAR(hot.label_prob.minCoeff(), 1.0 / 3, 1e-6);
  // T -> 0: a hard assignment to the nearest link.
  const EdgePrior cold = ComputeEdgePrior(obs, model, 3, 9.5, 1e-3);
  for (size_t i = 0; i < obs.size(); ++i) {
    int best;
    EXPECT_NEAR(cold.label_prob.row(i).maxCoeff(&best), 1.0, 1e-9);
    EXPECT_EQ(best, static_cast<int>(i % 3));
  }
  // In between, the nearest link is the most probable but not certain.
  const EdgePrior mid = ComputeEdgePrior(obs, model, 3, 9.5, 15.0);
  EXPECT_LT(mid.label_prob.maxCoeff(), 1.0);
  EXPECT_GT(mid.label_prob.minCoeff(), 0.0);
}

TEST(EdgePrior, HiddenLinkLowersItsCameraWeight) {
  // Camera 0 sees links 0-2; in camera 1 link 2 is hidden (no synthesized fragments, no edges
  // of it observed): its observations get the occluded-part distance for link 2, so P(c=1|l=2)
  // drops.
  const EdgePrior seen = ComputeEdgePrior(Observations(4), ModelFragments(true), 3, 9.5, 15.0);
  const EdgePrior hidden =
      ComputeEdgePrior(Observations(4, false), ModelFragments(false), 3, 9.5, 15.0);
  const Eigen::MatrixXd pc = CameraWeights({seen, hidden}, false);
  EXPECT_LT(pc(2, 1), 0.2 * pc(2, 0));
  EXPECT_NEAR(pc(0, 0), pc(0, 1), 0.1);  // a link both see: about even
  const Eigen::MatrixXd uniform = CameraWeights({seen, hidden}, true);
  EXPECT_DOUBLE_EQ(uniform(2, 1), 0.5);
}

// ComputeEdgePrior is EdgePriorFromDistances on D_l(o) = min over link l's fragments of d_P,
// with D_occ (the mean over all pairs) in the column of a link without fragments.
TEST(EdgePrior, FragmentsAreDistancesThenTheSoftmax) {
  const auto obs = Observations(5);
  const auto model = ModelFragments(false);  // link 2 (and 3) without fragments
  const int L = 4;
  Eigen::MatrixXd d(obs.size(), L);
  double all_pairs = 0;
  for (size_t i = 0; i < obs.size(); ++i) {
    for (int l = 0; l < L; ++l) d(i, l) = std::numeric_limits<double>::infinity();
    for (const Fragment& p : model) {
      const double dp = FragmentDistance(obs[i], p, 9.5);
      all_pairs += dp;
      d(i, p.link) = std::min(d(i, p.link), dp);
    }
  }
  d.col(2).setConstant(all_pairs / (double(obs.size()) * model.size()));
  d.col(3) = d.col(2);
  const EdgePrior a = ComputeEdgePrior(obs, model, L, 9.5, 15.0);
  const EdgePrior b = EdgePriorFromDistances(d, 15.0);
  EXPECT_EQ(a.label_prob, b.label_prob);
  EXPECT_EQ(a.weights, b.weights);
  EXPECT_EQ(a.label_mass, b.label_mass);
}

// Eqs. (9), (4), (5) on a hand-made distance matrix.
TEST(EdgePrior, FromDistancesIsTheSoftmaxOfMinusDOverT) {
  Eigen::MatrixXd d(2, 2);
  d << 0, 10,  // observation 0: at link 0, 10 px from link 1
      1e6, 0;  // observation 1: at link 1; a huge distance must not underflow to 0/0
  const EdgePrior p = EdgePriorFromDistances(d, 10.0);
  const double e = std::exp(-1.0);
  EXPECT_NEAR(p.label_prob(0, 0), 1 / (1 + e), 1e-15);
  EXPECT_NEAR(p.label_prob(0, 1), e / (1 + e), 1e-15);
  EXPECT_EQ(p.label_prob(1, 0), 0.0);
  EXPECT_EQ(p.label_prob(1, 1), 1.0);
  EXPECT_NEAR(p.label_mass[1], 1 + e / (1 + e), 1e-15);
  EXPECT_NEAR(p.weights(1, 0), (e / (1 + e)) / p.label_mass[1], 1e-15);
  EXPECT_NEAR(p.weights.row(0).sum(), 1.0, 1e-15);
  // No observations: no mass, no weights.
  const EdgePrior empty = EdgePriorFromDistances(Eigen::MatrixXd(0, 3), 10.0);
  EXPECT_EQ(empty.label_mass, Eigen::VectorXd::Zero(3));
  EXPECT_EQ(empty.weights.rows(), 3);
  EXPECT_EQ(empty.weights.cols(), 0);
}

}  // namespace
}  // namespace mocap
