#include "mocap/edge_prior.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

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

// ComputeEdgePrior as it was before the D_occ sum became conditional and the minima SIMD: the
// reference the current one must equal bit for bit.
EdgePrior ReferenceEdgePrior(const std::vector<Fragment>& observed,
                             const std::vector<Fragment>& model, int num_links, double lambda,
                             double temperature) {
  const int no = static_cast<int>(observed.size());
  const int L = num_links;
  Eigen::MatrixXd d = Eigen::MatrixXd::Constant(no, L, std::numeric_limits<double>::infinity());
  std::vector<bool> present(L, false);
  for (const Fragment& p : model) present[p.link] = true;
  double all_pairs = 0;
  for (int i = 0; i < no; ++i) {
    for (const Fragment& p : model) {
      const double dx = observed[i].x - p.x, dy = observed[i].y - p.y;
      double dt = std::fmod(std::fabs(double(observed[i].theta) - double(p.theta)), M_PI);
      dt = std::min(dt, M_PI - dt);
      const double dp = std::sqrt(dx * dx + dy * dy) + lambda * dt;
      all_pairs += dp;
      d(i, p.link) = std::min(d(i, p.link), dp);
    }
  }
  const double d_occ = (no > 0 && !model.empty()) ? all_pairs / (double(no) * model.size()) : 0.0;
  for (int l = 0; l < L; ++l) {
    if (!present[l]) d.col(l).setConstant(d_occ);
  }
  return EdgePriorFromDistances(d, temperature);
}

bool SameBits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

void ExpectEqualsReference(const std::vector<Fragment>& obs, const std::vector<Fragment>& model,
                           int L, const char* what) {
  for (const double lambda : {9.5, 0.0, 0.31}) {
    const EdgePrior a = ComputeEdgePrior(obs, model, L, lambda, 15.0);
    const EdgePrior b = ReferenceEdgePrior(obs, model, L, lambda, 15.0);
    EXPECT_TRUE(SameBits(a.label_prob, b.label_prob)) << what << " lambda " << lambda;
    EXPECT_TRUE(SameBits(a.weights, b.weights)) << what << " lambda " << lambda;
    EXPECT_TRUE(SameBits(a.label_mass, b.label_mass)) << what << " lambda " << lambda;
  }
}

// Person-sized sets (|O| ~ 1000, |Pi| ~ 750 over 10 links) at random positions and
// orientations in [0, pi), with and without occluded links, and odd sizes for the SIMD tails.
TEST(EdgePrior, EqualsTheBruteForceReferenceBitForBit) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> ux(100.f, 500.f), uy(20.f, 470.f);
  std::uniform_real_distribution<float> ut(0.f, static_cast<float>(M_PI));
  const int L = 10;
  auto random_set = [&](int n, int links) {
    std::vector<Fragment> f(static_cast<size_t>(n));
    for (int k = 0; k < n; ++k) {
      f[k] = {ux(rng), uy(rng), ut(rng), links > 0 ? k % links : -1};
      if (f[k].theta >= static_cast<float>(M_PI)) f[k].theta = 0.f;
    }
    return f;
  };
  const std::vector<Fragment> obs = random_set(1000, 0);
  ExpectEqualsReference(obs, random_set(747, L), L, "all links");
  std::vector<Fragment> model = random_set(750, L);
  model.erase(std::remove_if(model.begin(), model.end(),
                             [](const Fragment& p) { return p.link == 3 || p.link == 7; }),
              model.end());
  ExpectEqualsReference(obs, model, L, "links 3, 7 occluded");
  for (const int n : {1, 2, 3, 5, 7}) {
    const std::vector<Fragment> small = random_set(n, 0);
    ExpectEqualsReference(small, model, L, "few observations, occluded");
    ExpectEqualsReference(small, random_set(n + 20, L), L, "few observations");
    ExpectEqualsReference(obs, random_set(n, 2), 3, "few model fragments, occluded");
  }
  ExpectEqualsReference({}, model, L, "no observations");
  ExpectEqualsReference(obs, {}, L, "no model");
}

// Ties (observations on model fragments, duplicated fragments, equal distances to two links),
// orientations at 0, near pi and outside [0, pi) (the general path with fmod), NaN.
TEST(EdgePrior, EqualsTheReferenceOnTiesWrapsAndNaN) {
  std::vector<Fragment> model = ModelFragments(false);
  model.push_back(model[3]);  // a duplicate
  std::vector<Fragment> obs;
  for (const Fragment& p : model) obs.push_back({p.x, p.y, p.theta, -1});
  obs.push_back({100.f, 10.f, static_cast<float>(M_PI / 2), -1});  // half-way between links
  obs.push_back({100.f, 10.f, 0.f, -1});
  obs.push_back({100.f, 10.f, std::nextafter(static_cast<float>(M_PI), 0.f), -1});
  ExpectEqualsReference(obs, model, 3, "ties");
  std::vector<Fragment> wrapped = obs;
  wrapped.push_back({60.f, 30.f, -0.25f, -1});
  wrapped.push_back({60.f, 30.f, 4.f, -1});
  wrapped.push_back({60.f, 30.f, static_cast<float>(M_PI), -1});
  ExpectEqualsReference(wrapped, model, 3, "thetas outside [0, pi)");
  std::vector<Fragment> model_wrapped = model;
  model_wrapped[5].theta = -1.f;
  ExpectEqualsReference(obs, model_wrapped, 3, "a model theta outside [0, pi)");
  // NaN: such a distance never wins a minimum; the all-NaN row of an occluded prior is NaN in
  // both (compared through the bits).
  std::vector<Fragment> with_nan = obs;
  with_nan.push_back({NAN, 30.f, 1.f, -1});
  with_nan.push_back({60.f, 30.f, NAN, -1});
  const EdgePrior a = ComputeEdgePrior(with_nan, ModelFragments(true), 3, 9.5, 15.0);
  const EdgePrior b = ReferenceEdgePrior(with_nan, ModelFragments(true), 3, 9.5, 15.0);
  EXPECT_TRUE(SameBits(a.label_prob, b.label_prob));
  EXPECT_TRUE(SameBits(a.weights, b.weights));
  const EdgePrior c = ComputeEdgePrior(with_nan, model, 3, 9.5, 15.0);
  const EdgePrior e = ReferenceEdgePrior(with_nan, model, 3, 9.5, 15.0);
  EXPECT_TRUE(SameBits(c.label_prob, e.label_prob));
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
