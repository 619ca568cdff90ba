#include "mocap/smoothing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mocap/skeleton.h"

namespace mocap {
namespace {

TEST(Smoothing, WeightsAreTheQuadraticLeastSquaresOnes) {
  const std::vector<double> w2 = SavitzkyGolayWeights(2);
  const std::vector<double> expected = {-3 / 35.0, 12 / 35.0, 17 / 35.0, 12 / 35.0, -3 / 35.0};
  ASSERT_EQ(w2.size(), 5u);
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(w2[k], expected[k], 1e-15);
  // Any h: the fit reproduces 1, k and k^2 exactly, so the weights' moments are 1, 0, 0.
  for (int h = 1; h <= 8; ++h) {
    const std::vector<double> w = SavitzkyGolayWeights(h);
    double m0 = 0, m1 = 0, m2 = 0;
    for (int k = -h; k <= h; ++k) {
      m0 += w[k + h];
      m1 += w[k + h] * k;
      m2 += w[k + h] * k * k;
    }
    EXPECT_NEAR(m0, 1, 1e-12) << h;
    EXPECT_NEAR(m1, 0, 1e-12) << h;
    EXPECT_NEAR(m2, 0, 1e-12) << h;
  }
}

// Every free coordinate moves on a parabola in time (an accelerating limb) about the middle of
// its range, far from its limits; `noise` (standard deviations of 5 mm / 0.01 rad) on top.
struct Track {
  KinematicSkeleton model{BodyDimensions{}};
  std::vector<State> truth, noisy;
  Track(int frames, double noise, bool moving) {
    std::mt19937 rng(3);
    std::normal_distribution<double> n(0, 1);
    State mid = model.DefaultPose();
    std::vector<bool> free(mid.size());
    for (int d = 0; d < mid.size(); ++d) {
      const double lo = model.lower_limits()[d], hi = model.upper_limits()[d];
      free[d] = hi - lo > 0.5;
      if (std::isfinite(lo) && std::isfinite(hi)) mid[d] = 0.5 * (lo + hi);
    }
    for (int t = 0; t < frames; ++t) {
      State x = mid, y = mid;
      for (int d = 0; d < x.size(); ++d) {
        if (!free[d]) continue;
        const bool mm = model.dof_kinds()[d] == DofKind::kTranslation;
        const double u = t - frames / 2.0;
        if (moving) x[d] += (mm ? 1.0 : 0.001) * u + (mm ? 0.05 : 0.00005) * u * u;
        y[d] = x[d] + noise * n(rng) * (mm ? 5.0 : 0.01);
      }
      truth.push_back(x);
      noisy.push_back(y);
    }
  }
};

TEST(Smoothing, APolynomialOfDegreeTwoPassesAndNoiseShrinks) {
  const Track clean(12, 0.0, true);
  for (int i = 0; i < 12; ++i) {
    const State s = SmoothedState(clean.model, clean.truth, i, 3);
    EXPECT_LT((s - clean.truth[i]).cwiseAbs().maxCoeff(), 1e-9) << "frame " << i;
  }
  const Track noisy(200, 1.0, false);
  double raw = 0, smooth = 0;
  for (int i = 2; i < 198; ++i) {
    raw += (noisy.noisy[i] - noisy.truth[i]).squaredNorm();
    smooth += (SmoothedState(noisy.model, noisy.noisy, i, 2) - noisy.truth[i]).squaredNorm();
  }
  // Independent noise: the variance falls to 17/35 of the raw one.
  EXPECT_NEAR(smooth / raw, 17.0 / 35.0, 0.08);
}

TEST(Smoothing, TheEndsAreRawAndAnAngleCrossingPiIsNotAveragedAcrossTheCircle) {
  const Track t(6, 1.0, true);
  EXPECT_EQ(SmoothedState(t.model, t.noisy, 0, 2), t.noisy[0]);
  EXPECT_EQ(SmoothedState(t.model, t.noisy, 5, 2), t.noisy[5]);
  EXPECT_EQ(SmoothedState(t.model, t.noisy, 1, 2), t.noisy[1]);  // a 3-frame window: exact
  EXPECT_EQ(SmoothedState(t.model, t.noisy, 3, 0), t.noisy[3]);  // lag 0: off
  // The torso's heading turning through +-pi at 0.01 rad per frame.
  const int heading = t.model.links()[0].dof_offset + 3;
  std::vector<State> turn;
  for (int k = -2; k <= 2; ++k) {
    State x = t.model.DefaultPose();
    x[heading] = M_PI - 0.005 + 0.01 * k;
    t.model.ReflectIntoLimits(&x);  // the last two wrap to about -pi
    turn.push_back(x);
  }
  ASSERT_LT(turn[4][heading], 0);
  const double h = SmoothedState(t.model, turn, 2, 2)[heading];
  EXPECT_NEAR(std::remainder(h - (M_PI - 0.005), 2 * M_PI), 0, 1e-9) << h;
}

TEST(Smoothing, ReadsItsBlockAndNamesABadLag) {
  EXPECT_EQ(ReadSmoothingOptions(ConfigNode(Json(), "/smoothing")).lag, 0);
  EXPECT_EQ(ReadSmoothingOptions(ConfigNode(Json{{"lag", 2}}, "/smoothing")).lag, 2);
  try {
    ReadSmoothingOptions(ConfigNode(Json{{"lag", -1}}, "/smoothing"));
    FAIL() << "a negative lag was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/smoothing/lag"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReadSmoothingOptions(ConfigNode(Json{{"window", 2}}, "/smoothing")), ConfigError);
}

}  // namespace
}  // namespace mocap
