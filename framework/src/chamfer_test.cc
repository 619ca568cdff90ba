// ModelFragmentIndex must return exactly (bit for bit) what a brute-force loop returns: the
// tracking results must not depend on how the nearest fragment is found.
#include "mocap/chamfer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

namespace mocap {
namespace {

constexpr float kLambda = 0.5f * 60.f / static_cast<float>(M_PI);  // the ocm default, px/rad

bool SameBits(float a, float b) { return std::memcmp(&a, &b, sizeof(float)) == 0; }

// Fragments every 2 px along random circles and segments, as contours of a body are.
std::vector<Fragment> ContourLike(std::mt19937* rng, int width, int height) {
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<Fragment> out;
  for (int shape = 0; shape < 12; ++shape) {
    const float cx = u(*rng) * width, cy = u(*rng) * height;
    if (shape % 2 == 0) {
      const float r = 5 + 60 * u(*rng);
      for (float a = 0; a < 2 * M_PI; a += 2.f / r) {
        Fragment f;
        f.x = cx + r * std::cos(a), f.y = cy + r * std::sin(a);
        f.theta = std::fmod(a + static_cast<float>(M_PI) / 2, static_cast<float>(M_PI));
        f.link = shape;
        if (f.x >= -0.5f && f.y >= -0.5f && f.x < width - 0.5f && f.y < height - 0.5f) {
          out.push_back(f);
        }
      }
    } else {
      const float a = u(*rng) * static_cast<float>(M_PI), len = 10 + 150 * u(*rng);
      for (float t = 0; t < len; t += 2) {
        Fragment f;
        f.x = std::min(std::max(cx + t * std::cos(a), 0.f), width - 1.f);
        f.y = std::min(std::max(cy + t * std::sin(a), 0.f), height - 1.f);
        f.theta = a;
        f.link = shape;
        out.push_back(f);
      }
    }
  }
  return out;
}

TEST(ModelFragmentIndex, EqualsBruteForceBitForBit) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  ModelFragmentIndex index;  // one index rebuilt per model set: stale buffers would show
  int checked = 0, within_tau = 0;
  for (int set = 0; set < 20; ++set) {
    const std::vector<Fragment> model = ContourLike(&rng, 400, 300);
    for (float tau : {30.f, 4.f, 100.f}) {
      index.Build(model, tau);
      ASSERT_EQ(index.size(), static_cast<int>(model.size()));
      for (int q = 0; q < 400; ++q) {
        Fragment o;
        // Around and beyond the image, on pixel centres and between them.
        o.x = -60 + 520 * u(rng), o.y = -60 + 420 * u(rng);
        if (q % 3 == 0) o.x = std::round(o.x), o.y = std::round(o.y);
        o.theta = u(rng) * static_cast<float>(M_PI);
        const float expected = NearestFragmentBruteForce(o, model, kLambda, tau);
        const float got = index.Nearest(o, kLambda);
        ASSERT_TRUE(SameBits(got, expected))
            << "set " << set << " tau " << tau << " query (" << o.x << ", " << o.y << ", "
            << o.theta << "): " << got << " vs brute force " << expected;
        ++checked;
        within_tau += expected < tau;
      }
    }
  }
  EXPECT_GT(within_tau, checked / 4);  // the queries do reach fragments, not only tau
}

TEST(ModelFragmentIndex, QueriesOnCellBordersAndCoincidentFragments) {
  // Fragments exactly on multiples of the cell size from the grid's origin, and queries on
  // them: the early exit must not skip a fragment filed in the neighbouring cell.
  std::vector<Fragment> model;
  for (int y = 0; y <= 64; y += 8) {
    for (int x = 0; x <= 64; x += 8) {
      Fragment f;
      f.x = static_cast<float>(x), f.y = static_cast<float>(y), f.theta = 0.25f * (x % 3);
      model.push_back(f);
      model.push_back(f);  // coincident duplicates
    }
  }
  ModelFragmentIndex index;
  index.Build(model, 30.f);
  std::vector<Fragment> queries;
  for (float y = -9.f; y <= 73.f; y += 0.5f) {
    for (float x = -9.f; x <= 73.f; x += 0.5f) {
      Fragment o;
      o.x = x, o.y = y, o.theta = 0.3f;
      queries.push_back(o);
    }
  }
  std::vector<float> all(queries.size());
  index.NearestAll(queries, kLambda, all.data());
  for (size_t i = 0; i < queries.size(); ++i) {
    const float expected = NearestFragmentBruteForce(queries[i], model, kLambda, 30.f);
    ASSERT_TRUE(SameBits(all[i], expected)) << queries[i].x << ", " << queries[i].y;
    ASSERT_TRUE(SameBits(index.Nearest(queries[i], kLambda), expected));
  }
}

TEST(ModelFragmentIndex, EmptyModelAndNonFiniteQueriesGiveTau) {
  ModelFragmentIndex index;
  index.Build({}, 30.f);
  Fragment o;
  o.x = 10, o.y = 10;
  EXPECT_EQ(index.Nearest(o, kLambda), 30.f);
  Fragment p;
  p.x = 10, p.y = 10;
  index.Build({p}, 30.f);
  EXPECT_EQ(index.Nearest(o, kLambda), 0.f);
  o.x = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(index.Nearest(o, kLambda), 30.f);
  o.x = std::numeric_limits<float>::infinity();
  EXPECT_EQ(index.Nearest(o, kLambda), 30.f);
  // Just inside and just beyond tau along an axis.
  o.x = 39.9f, o.y = 10, o.theta = 0;
  EXPECT_TRUE(
      SameBits(index.Nearest(o, kLambda), NearestFragmentBruteForce(o, {p}, kLambda, 30.f)));
  EXPECT_LT(index.Nearest(o, kLambda), 30.f);
  o.x = 40.5f;
  EXPECT_EQ(index.Nearest(o, kLambda), 30.f);
}

}  // namespace
}  // namespace mocap
