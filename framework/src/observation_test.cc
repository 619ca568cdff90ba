// Tests for observation features: foreground, edge fragments and the directional DT.
#include "mocap/observation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;

cv::Mat EllipseKernelForTest(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

// Circular distance between orientation channels (orientation is mod pi, so Q-1 and 0 touch).
int CircDist(int a, int b, int q_count) {
  const int d = std::abs(a - b) % q_count;
  return std::min(d, q_count - d);
}

TEST(OrientationDistanceTest, SymmetricWrapsAndBounded) {
  EXPECT_NEAR(OrientationDistance(0.0, kPi - 0.01), 0.01, 1e-12);
  EXPECT_NEAR(OrientationDistance(kPi - 0.01, 0.0), 0.01, 1e-12);
  EXPECT_NEAR(OrientationDistance(0.0, kPi / 2), kPi / 2, 1e-12);
  EXPECT_NEAR(OrientationDistance(0.2, 0.2 + kPi), 0.0, 1e-12);
  EXPECT_NEAR(OrientationDistance(0.3, 0.1), 0.2, 1e-12);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  for (int i = 0; i < 1000; ++i) {
    const double a = u(rng), b = u(rng);
    const double d = OrientationDistance(a, b);
    EXPECT_NEAR(d, OrientationDistance(b, a), 1e-12);
    EXPECT_GE(d, 0.0);
    EXPECT_LE(d, kPi / 2 + 1e-12);
  }
}

// Checks every pixel and channel of a DT against the definition
//   DT3(x,q) = min(tau, min_f [min(tau, |x - round(f)|) + lambda_step * circdist(q, q_f)]),
// fragments whose rounded pixel is outside the image being ignored. Returns how many entries
// are below tau and how many are strictly lowered by the orientation relaxation, so callers can
// make sure the comparison is not vacuous.
void ExpectMatchesBruteForce(const std::vector<Fragment>& fragments, int width, int height,
                             const DistanceTransformOptions& options, int* below_tau,
                             int* relaxed) {
  const DirectionalDistanceTransform dt(fragments, width, height, options);
  ASSERT_EQ(dt.width(), width);
  ASSERT_EQ(dt.height(), height);
  const double tau = options.truncation;
  const int q_count = options.orientations;
  *below_tau = *relaxed = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (int q = 0; q < q_count; ++q) {
        double expected = tau, same_channel = tau;
        for (const Fragment& f : fragments) {
          const double fx = std::floor(f.x + 0.5), fy = std::floor(f.y + 0.5);
          if (fx < 0 || fy < 0 || fx >= width || fy >= height) continue;  // ignored, as specified
          const double d = std::min(tau, std::hypot(x - fx, y - fy));
          const int fq = dt.Channel(f.theta);
          expected = std::min(expected, d + options.lambda_step * CircDist(q, fq, q_count));
          if (fq == q) same_channel = std::min(same_channel, d);
        }
        expected = std::min(expected, tau);
        // Query at the channel centre, slightly off-pixel, to exercise rounding too.
        const float theta = static_cast<float>((q + 0.5) * kPi / q_count);
        ASSERT_EQ(dt.Channel(theta), q);
        const float got = dt.Lookup(x + 0.3f, y - 0.4f, theta);
        // PRECISE distanceTransform and the disc stamping are exact Euclidean; the only error
        // is float rounding of the lambda_step sums, far below 1e-3.
        ASSERT_NEAR(got, expected, 1e-3) << "x=" << x << " y=" << y << " q=" << q;
        *below_tau += expected < tau;
        *relaxed += expected < same_channel - 1e-6;
      }
    }
  }
}

std::vector<Fragment> RandomFragments(int n, int width, int height, unsigned seed) {
  std::mt19937 rng(seed);
  // A margin outside the image checks that off-image fragments are ignored.
  std::uniform_real_distribution<float> ux(-2.f, width + 1.f), uy(-2.f, height + 1.f);
  std::uniform_real_distribution<float> ut(0.f, static_cast<float>(kPi) - 1e-4f);
  std::vector<Fragment> fragments(static_cast<size_t>(n));
  for (auto& f : fragments) f = {ux(rng), uy(rng), ut(rng), -1};
  return fragments;
}

TEST(DirectionalDistanceTransformTest, MatchesBruteForceSparse) {
  const int width = 40, height = 30;
  DistanceTransformOptions options;
  options.orientations = 8;
  options.lambda_step = 1.5;  // large enough that the relaxation actually changes values
  options.truncation = 12.0;  // small enough that truncation matters on a 40x30 image
  int below_tau = 0, relaxed = 0;
  ExpectMatchesBruteForce(RandomFragments(15, width, height, 42), width, height, options,
                          &below_tau, &relaxed);
  // Guard against a vacuous test: both truncation and relaxation must be active.
  EXPECT_GT(below_tau, width * height);
  EXPECT_GT(relaxed, width * height);
  EXPECT_LT(below_tau, width * height * options.orientations);
}

TEST(DirectionalDistanceTransformTest, MatchesBruteForceDenseAndMixed) {
  // Many fragments per channel: the cv::distanceTransform path instead of disc stamping.
  const int width = 40, height = 30;
  DistanceTransformOptions options;
  options.orientations = 8;
  options.lambda_step = 0.5;
  options.truncation = 12.0;
  int below_tau = 0, relaxed = 0;
  ExpectMatchesBruteForce(RandomFragments(600, width, height, 5), width, height, options,
                          &below_tau, &relaxed);
  EXPECT_GT(relaxed, 100);
  // Mixed: one dense channel (theta ~ 0.1) plus a few sparse ones, Q = 5, fractional tau.
  std::vector<Fragment> fragments = RandomFragments(8, width, height, 9);
  for (Fragment f : RandomFragments(300, width, height, 11)) {
    f.theta = 0.1f;
    fragments.push_back(f);
  }
  options.orientations = 5;
  options.truncation = 7.5;
  options.lambda_step = 2.0;
  ExpectMatchesBruteForce(fragments, width, height, options, &below_tau, &relaxed);
  EXPECT_GT(relaxed, 100);
  EXPECT_LT(below_tau, width * height * options.orientations);
}

TEST(DirectionalDistanceTransformTest, LookupOutsideAndEmpty) {
  DistanceTransformOptions options;
  const DirectionalDistanceTransform empty({}, 20, 10, options);
  const float tau = static_cast<float>(options.truncation);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 20; ++x) EXPECT_EQ(empty.Lookup(x, y, 1.0f), tau);

  const DirectionalDistanceTransform dt({{5.f, 5.f, 0.5f, -1}}, 20, 10, options);
  EXPECT_EQ(dt.Lookup(5.f, 5.f, 0.5f), 0.f);
  EXPECT_EQ(dt.Lookup(5.4f, 4.6f, 0.5f), 0.f);
  EXPECT_FLOAT_EQ(dt.Lookup(8.f, 9.f, 0.5f), 5.f);
  EXPECT_EQ(dt.Lookup(-0.6f, 5.f, 0.5f), tau);
  EXPECT_EQ(dt.Lookup(19.6f, 5.f, 0.5f), tau);
  EXPECT_EQ(dt.Lookup(5.f, 9.5f, 0.5f), tau);
  EXPECT_EQ(dt.Lookup(NAN, 5.f, 0.5f), tau);
  EXPECT_EQ(DirectionalDistanceTransform().Lookup(0.f, 0.f, 0.f), tau);
  // Channels wrap: theta + pi is the same line.
  EXPECT_EQ(dt.Channel(0.5f), dt.Channel(0.5f + static_cast<float>(kPi)));
  EXPECT_EQ(dt.Channel(0.f), 0);
  EXPECT_EQ(dt.Channel(std::nextafter(static_cast<float>(kPi), 0.f)), options.orientations - 1);
  // Neighbouring channel across the wrap-around costs one step.
  const DirectionalDistanceTransform wrap({{5.f, 5.f, 0.01f, -1}}, 20, 10, options);
  EXPECT_FLOAT_EQ(wrap.Lookup(5.f, 5.f, static_cast<float>(kPi) - 0.01f),
                  static_cast<float>(options.lambda_step));
}

// Its speed is part of `mocap bench`'s frame preparation, not of this test.
TEST(DirectionalDistanceTransformTest, ThreadInvariance) {
  // A person-sized cloud of ~1000 fragments on a HumanEva-sized image (656x490), Q = 60.
  const int width = 656, height = 490;
  std::mt19937 rng(3);
  std::normal_distribution<float> nx(328.f, 60.f), ny(245.f, 110.f);
  std::uniform_real_distribution<float> ut(0.f, 3.14f);
  std::vector<Fragment> fragments(1000);
  for (auto& f : fragments) f = {nx(rng), ny(rng), ut(rng), -1};
  const DistanceTransformOptions options;  // Q = 60, lambda 0.5, tau 30

  const DirectionalDistanceTransform dt(fragments, width, height, options);

  // Parallel construction must be bit-identical to a single-threaded one.
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const DirectionalDistanceTransform serial(fragments, width, height, options);
  cv::setNumThreads(threads);
  for (int y = 0; y < height; y += 3) {
    for (int x = 0; x < width; x += 3) {
      for (int q = 0; q < options.orientations; ++q) {
        const float theta = static_cast<float>((q + 0.5) * kPi / options.orientations);
        ASSERT_EQ(dt.Lookup(x, y, theta), serial.Lookup(x, y, theta));
      }
    }
  }
}

// --- The directional DT as it was before it stored only the pixels near fragments: full-image
// channels, the four-pass relaxation, fmod in every channel lookup. Kept verbatim (minus the
// choice comments) as the reference the current one must equal bit for bit. ---
namespace reference {

float WrapOrientation(double theta) {
  double t = std::fmod(theta, kPi);
  if (t < 0.0) t += kPi;
  float f = static_cast<float>(t);
  if (!(f < static_cast<float>(kPi))) f = 0.f;
  return f;
}

double RoundPixel(double v) { return std::floor(v + 0.5); }

int Channel(float theta, int orientations) {
  const int q_count = std::max(orientations, 1);
  const double t = WrapOrientation(theta);
  const int q = static_cast<int>(std::floor(t / kPi * q_count));
  return std::min(std::max(q, 0), q_count - 1);
}

void RelaxRow(float* dst, const float* src, int width, float step) {
  for (int x = 0; x < width; ++x) dst[x] = std::min(dst[x], src[x] + step);
}

class DirectionalDT {
 public:
  DirectionalDT(const std::vector<Fragment>& fragments, int width, int height,
                const DistanceTransformOptions& options)
      : width_(width), height_(height), options_(options) {
    const int q_count = options.orientations;
    const float tau = static_cast<float>(options.truncation);
    const float step = static_cast<float>(options.lambda_step);
    std::vector<std::vector<cv::Point>> points(static_cast<size_t>(q_count));
    for (const Fragment& f : fragments) {
      const double rx = RoundPixel(f.x), ry = RoundPixel(f.y);
      if (!(rx >= 0 && ry >= 0 && rx < width && ry < height)) continue;
      points[static_cast<size_t>(Channel(f.theta, q_count))].emplace_back(static_cast<int>(rx),
                                                                          static_cast<int>(ry));
    }
    channels_.resize(static_cast<size_t>(q_count));
    const int radius = static_cast<int>(std::ceil(options.truncation));
    const int margin = radius + 1;
    const int side = 2 * radius + 1;
    const double tau2 = options.truncation * options.truncation;
    std::vector<float> disc(static_cast<size_t>(side) * side);
    std::vector<int> half_width(static_cast<size_t>(side), -1);
    int64_t disc_area = 0;
    for (int dy = -radius; dy <= radius; ++dy) {
      for (int dx = -radius; dx <= radius; ++dx) {
        const double d2 = static_cast<double>(dx) * dx + static_cast<double>(dy) * dy;
        disc[static_cast<size_t>((dy + radius) * side + dx + radius)] =
            static_cast<float>(std::sqrt(d2));
        if (d2 < tau2) half_width[dy + radius] = std::max(half_width[dy + radius], std::abs(dx));
      }
      disc_area += 2 * half_width[dy + radius] + 1;
    }
    constexpr int64_t kDtPixelCost = 8;
    for (int q = 0; q < q_count; ++q) {
      cv::Mat& channel = channels_[static_cast<size_t>(q)];
      channel = cv::Mat(height, width, CV_32F, cv::Scalar(tau));
      const auto& pts = points[static_cast<size_t>(q)];
      if (pts.empty()) continue;
      int x0 = width, y0 = height, x1 = -1, y1 = -1;
      for (const cv::Point& p : pts) {
        x0 = std::min(x0, p.x), y0 = std::min(y0, p.y);
        x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
      }
      const cv::Rect roi(
          cv::Point(std::max(x0 - margin, 0), std::max(y0 - margin, 0)),
          cv::Point(std::min(x1 + margin + 1, width), std::min(y1 + margin + 1, height)));
      if (static_cast<int64_t>(pts.size()) * disc_area <= kDtPixelCost * roi.area()) {
        ++stamped_;
        for (const cv::Point& p : pts) {
          for (int dy = std::max(-radius, -p.y); dy <= std::min(radius, height - 1 - p.y); ++dy) {
            const int hw = half_width[dy + radius];
            const int xa = std::max(p.x - hw, 0), xb = std::min(p.x + hw, width - 1);
            float* row = channel.ptr<float>(p.y + dy);
            const float* d = &disc[static_cast<size_t>((dy + radius) * side + (xa - p.x) + radius)];
            for (int x = xa; x <= xb; ++x) row[x] = std::min(row[x], d[x - xa]);
          }
        }
      } else {
        ++dense_;
        cv::Mat binary(roi.size(), CV_8U, cv::Scalar(255));
        for (const cv::Point& p : pts) binary.at<uint8_t>(p.y - roi.y, p.x - roi.x) = 0;
        cv::Mat dt;
        cv::distanceTransform(binary, dt, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
        cv::Mat target = channel(roi);
        cv::min(dt, tau, target);
      }
    }
    if (q_count == 1) return;
    std::vector<float*> rows(static_cast<size_t>(q_count));
    for (int y = 0; y < height; ++y) {
      for (int q = 0; q < q_count; ++q) rows[q] = channels_[static_cast<size_t>(q)].ptr<float>(y);
      for (int rep = 0; rep < 2; ++rep) {
        RelaxRow(rows[0], rows[q_count - 1], width, step);
        for (int q = 1; q < q_count; ++q) RelaxRow(rows[q], rows[q - 1], width, step);
      }
      for (int rep = 0; rep < 2; ++rep) {
        RelaxRow(rows[q_count - 1], rows[0], width, step);
        for (int q = q_count - 1; q > 0; --q) RelaxRow(rows[q - 1], rows[q], width, step);
      }
    }
  }

  float Lookup(float x, float y, float theta) const {
    const float tau = static_cast<float>(options_.truncation);
    const double rx = RoundPixel(x), ry = RoundPixel(y);
    if (channels_.empty() || !(rx >= 0 && ry >= 0 && rx < width_ && ry < height_)) return tau;
    return channels_[static_cast<size_t>(Channel(theta, options_.orientations))].at<float>(
        static_cast<int>(ry), static_cast<int>(rx));
  }
  int stamped() const { return stamped_; }
  int dense() const { return dense_; }

 private:
  int width_, height_;
  DistanceTransformOptions options_;
  std::vector<cv::Mat> channels_;
  int stamped_ = 0, dense_ = 0;
};

}  // namespace reference

// Bit patterns, so that a test failure shows -0 vs 0 or NaN payloads too.
uint32_t Bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

// Thetas that stress the channel function: both sides of every channel boundary (a few floats
// each way), 0, -0, just below and above pi, multiples of pi, negative, huge, inf, NaN.
std::vector<float> ChannelTestThetas(int q_count) {
  std::vector<float> thetas = {0.f,
                               -0.f,
                               static_cast<float>(kPi),
                               std::nextafter(static_cast<float>(kPi), 0.f),
                               std::nextafter(static_cast<float>(kPi), 10.f),
                               static_cast<float>(2 * kPi),
                               static_cast<float>(-kPi),
                               -1e-30f,
                               1e-30f,
                               std::numeric_limits<float>::denorm_min(),
                               -std::numeric_limits<float>::denorm_min(),
                               1e30f,
                               -1e30f,
                               std::numeric_limits<float>::max(),
                               std::numeric_limits<float>::infinity(),
                               -std::numeric_limits<float>::infinity(),
                               std::numeric_limits<float>::quiet_NaN()};
  for (int q = 0; q <= q_count; ++q) {
    for (const double period : {0.0, kPi, -kPi, 3 * kPi}) {
      float t = static_cast<float>(q * kPi / q_count + period);
      for (int k = 0; k < 6; ++k) t = std::nextafter(t, -100.f);
      for (int k = 0; k < 13; ++k, t = std::nextafter(t, 100.f)) thetas.push_back(t);
    }
  }
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> in_range(0.f, static_cast<float>(kPi));
  std::uniform_real_distribution<float> wide(-20.f, 20.f);
  for (int i = 0; i < 20000; ++i) thetas.push_back(in_range(rng));
  for (int i = 0; i < 5000; ++i) thetas.push_back(wide(rng));
  return thetas;
}

TEST(DirectionalDistanceTransformTest, ChannelEqualsTheWrappedReference) {
  for (const int q_count : {1, 2, 7, 60, 180}) {
    DistanceTransformOptions options;
    options.orientations = q_count;
    const DirectionalDistanceTransform dt({}, 4, 4, options);
    for (const float theta : ChannelTestThetas(q_count)) {
      ASSERT_EQ(dt.Channel(theta), reference::Channel(theta, q_count))
          << "Q=" << q_count << " theta=" << theta << " bits=" << Bits(theta);
    }
  }
}

// Positions around, on and off the image and the stored region: every pixel centre, offsets
// that round either way (0.5 exactly rounds up), the image border +-0.5, far away, NaN, inf.
std::vector<cv::Point2f> LookupTestPositions(int width, int height, int grid_step) {
  std::vector<cv::Point2f> positions;
  for (int y = -2; y < height + 2; y += grid_step) {
    for (int x = -2; x < width + 2; x += grid_step) positions.emplace_back(x, y);
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const float w = static_cast<float>(width), h = static_cast<float>(height);
  const float edges[] = {-0.5f,
                         std::nextafter(-0.5f, -1.f),
                         std::nextafter(-0.5f, 0.f),
                         -0.f,
                         0.49999997f,
                         0.5f,
                         w - 0.5f,
                         std::nextafter(w - 0.5f, 0.f),
                         w - 1.f,
                         h - 0.5f,
                         std::nextafter(h - 0.5f, 0.f),
                         h - 1.f,
                         1e9f,
                         -1e9f,
                         nan,
                         inf,
                         -inf};
  for (const float a : edges) {
    for (const float b : edges) positions.emplace_back(a, b);
    positions.emplace_back(a, h / 2), positions.emplace_back(w / 2, a);
  }
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> ux(-40.f, w + 40.f), uy(-40.f, h + 40.f);
  for (int i = 0; i < 20000; ++i) positions.emplace_back(ux(rng), uy(rng));
  // Exactly half-way between pixels, where rounding decides.
  std::uniform_int_distribution<int> ix(-1, width), iy(-1, height);
  for (int i = 0; i < 5000; ++i) positions.emplace_back(ix(rng) + 0.5f, iy(rng) - 0.5f);
  return positions;
}

// The current DT equals the reference at every pixel centre and channel, and at the positions
// and thetas above; returns how many lookups were below tau (so a test is not vacuous).
int64_t ExpectEqualsReference(const std::vector<Fragment>& fragments, int width, int height,
                              const DistanceTransformOptions& options, int grid_step,
                              int* dense_channels) {
  const DirectionalDistanceTransform dt(fragments, width, height, options);
  const reference::DirectionalDT ref(fragments, width, height, options);
  *dense_channels = ref.dense();
  const float tau = static_cast<float>(options.truncation);
  int64_t below_tau = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (int q = 0; q < options.orientations; ++q) {
        const float theta = static_cast<float>((q + 0.5) * kPi / options.orientations);
        const float got = dt.Lookup(x, y, theta), want = ref.Lookup(x, y, theta);
        if (Bits(got) != Bits(want)) {
          ADD_FAILURE() << "x=" << x << " y=" << y << " q=" << q << ": " << got << " vs " << want;
          return below_tau;
        }
        below_tau += want < tau;
      }
    }
  }
  const std::vector<float> thetas = ChannelTestThetas(options.orientations);
  size_t k = 0;
  for (const cv::Point2f& p : LookupTestPositions(width, height, grid_step)) {
    for (int j = 0; j < 3; ++j, k = (k + 7919) % thetas.size()) {
      const float got = dt.Lookup(p.x, p.y, thetas[k]), want = ref.Lookup(p.x, p.y, thetas[k]);
      if (Bits(got) != Bits(want)) {
        ADD_FAILURE() << "x=" << p.x << " y=" << p.y << " theta=" << thetas[k] << ": " << got
                      << " vs " << want;
        return below_tau;
      }
    }
  }
  return below_tau;
}

// A person-like foreground (head, torso, arms, legs) on a textured background, through the
// real feature pipeline.
std::vector<Fragment> SyntheticPersonFragments(int width, int height, int max_fragments) {
  cv::RNG rng(99);
  cv::Mat background(height, width, CV_8UC3);
  rng.fill(background, cv::RNG::UNIFORM, cv::Scalar::all(70), cv::Scalar::all(130));
  cv::Mat image = background.clone();
  const cv::Scalar shirt(40, 60, 200), skin(120, 170, 230), trousers(90, 40, 30);
  const int cx = width / 2, top = height / 8;
  cv::circle(image, {cx, top + 20}, 18, skin, cv::FILLED);
  cv::ellipse(image, {cx, top + 100}, {35, 65}, 0, 0, 360, shirt, cv::FILLED);
  cv::line(image, {cx - 30, top + 60}, {cx - 95, top + 120}, shirt, 14);
  cv::line(image, {cx + 30, top + 60}, {cx + 70, top + 150}, shirt, 14);
  cv::line(image, {cx - 15, top + 160}, {cx - 40, height - 20}, trousers, 20);
  cv::line(image, {cx + 15, top + 160}, {cx + 25, height - 10}, trousers, 20);
  cv::rectangle(image, {cx - 10, top + 80}, {cx + 10, top + 120}, cv::Scalar(250, 250, 250),
                cv::FILLED);  // interior edges for the appearance fragments
  const cv::Mat mask = ExtractForeground(image, background, ForegroundOptions());
  EdgeOptions options;
  options.max_fragments = max_fragments;
  return ExtractEdgeFragments(image, mask, options);
}

TEST(DirectionalDistanceTransformTest, EqualsTheFullImageReferenceOnAPerson) {
  const int width = 240, height = 200;
  const std::vector<Fragment> fragments = SyntheticPersonFragments(width, height, 1000);
  ASSERT_GT(fragments.size(), 500u);
  const DistanceTransformOptions options;  // Q = 60, lambda 0.5, tau 30
  int dense = 0;
  const int64_t below = ExpectEqualsReference(fragments, width, height, options, 1, &dense);
  // Not vacuous: much is below tau, but not all (the person leaves room outside the region).
  EXPECT_GT(below, int64_t{width} * height * 10);
  EXPECT_LT(below, int64_t{width} * height * options.orientations * 9 / 10);
}

TEST(DirectionalDistanceTransformTest, EqualsTheReferenceWithDenseChannelsAndOddOptions) {
  const int width = 90, height = 70;
  // Two straight edges of one orientation make their channel dense (the distanceTransform
  // path), plus scattered fragments, some off the image or NaN.
  std::vector<Fragment> fragments = RandomFragments(40, width, height, 31);
  for (int y = 10; y < 60; ++y) {
    fragments.push_back({30.f, static_cast<float>(y), static_cast<float>(kPi / 2), -1});
    fragments.push_back({31.4f, y + 0.2f, static_cast<float>(kPi / 2) + 0.001f, -1});
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  fragments.push_back({nan, 5.f, 0.3f, -1});
  fragments.push_back({5.f, 5.f, nan, -1});  // NaN theta: channel 0
  fragments.push_back({7.f, 60.f, -2.f, -1});
  fragments.push_back({-0.5f, 3.f, 10.f, -1});   // rounds to 0: inside
  fragments.push_back({89.5f, 3.f, 1.f, -1});    // rounds to 90: outside
  fragments.push_back({-0.51f, 3.f, 1.f, -1});   // outside
  fragments.push_back({1e20f, 1e20f, 1.f, -1});  // far outside
  struct Case {
    int q;
    double lambda, tau;
  };
  int total_dense = 0;
  for (const Case& c : {Case{60, 0.5, 30}, Case{7, 1.5, 12.5}, Case{8, 0.0, 10}, Case{1, 0.5, 9},
                        Case{2, 3.0, 20}, Case{5, 0.3, 4.2}, Case{180, 0.05, 30}}) {
    DistanceTransformOptions options;
    options.orientations = c.q;
    options.lambda_step = c.lambda;
    options.truncation = c.tau;
    int dense = 0;
    const int64_t below = ExpectEqualsReference(fragments, width, height, options, 3, &dense);
    EXPECT_GT(below, 0) << "Q=" << c.q;
    total_dense += dense;
  }
  EXPECT_GT(total_dense, 3);  // the distanceTransform path was exercised
  // No fragment at all, or none inside the image: tau everywhere.
  int dense = 0;
  EXPECT_EQ(ExpectEqualsReference({}, width, height, DistanceTransformOptions(), 5, &dense), 0);
  EXPECT_EQ(ExpectEqualsReference({{-5.f, 3.f, 1.f, -1}}, width, height, DistanceTransformOptions(),
                                  5, &dense),
            0);
}

double IoU(const cv::Mat& a, const cv::Mat& b) {
  const double inter = cv::countNonZero(a & b);
  const double uni = cv::countNonZero(a | b);
  return uni > 0 ? inter / uni : 1.0;
}

TEST(ExtractForegroundTest, RecoversEllipseAndRemovesSpeckles) {
  const int width = 200, height = 150;
  cv::RNG rng(12345);
  // Textured background: a random mid-gray pattern.
  cv::Mat background(height, width, CV_8UC3);
  rng.fill(background, cv::RNG::UNIFORM, cv::Scalar(60, 60, 60), cv::Scalar(140, 140, 140));
  cv::Mat image = background.clone();
  // Mild sensor noise on the frame.
  cv::Mat noise(height, width, CV_16SC3);
  rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(4));
  cv::Mat image16;
  image.convertTo(image16, CV_16SC3);
  image16 += noise;
  image16.convertTo(image, CV_8UC3);
  // The "person": a filled ellipse in a distinct colour.
  cv::Mat truth = cv::Mat::zeros(height, width, CV_8U);
  const cv::Point center(100, 75);
  const cv::Size axes(40, 55);
  cv::ellipse(image, center, axes, 0, 0, 360, cv::Scalar(30, 200, 230), cv::FILLED);
  cv::ellipse(truth, center, axes, 0, 0, 360, cv::Scalar(255), cv::FILLED);
  // Salt noise: isolated saturated pixels everywhere.
  for (int i = 0; i < 300; ++i) {
    image.at<cv::Vec3b>(rng.uniform(0, height), rng.uniform(0, width)) = cv::Vec3b(255, 255, 255);
  }
  // Small 2x2 specks (removed by the opening) and a 6x6 blob (removed by the area filter).
  const cv::Point specks[] = {{10, 10}, {180, 20}, {15, 130}, {170, 135}};
  for (const auto& p : specks) {
    cv::rectangle(image, p, p + cv::Point(1, 1), cv::Scalar(255, 0, 255), cv::FILLED);
  }
  cv::rectangle(image, cv::Point(175, 70), cv::Point(180, 75), cv::Scalar(0, 255, 0), cv::FILLED);

  ForegroundOptions options;
  const cv::Mat mask = ExtractForeground(image, background, options);
  ASSERT_EQ(mask.type(), CV_8U);
  ASSERT_EQ(mask.size(), image.size());
  EXPECT_GT(IoU(mask, truth), 0.95);
  // Nothing survives far from the ellipse.
  cv::Mat far;
  cv::dilate(truth, far, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(11, 11)));
  EXPECT_EQ(cv::countNonZero(mask & ~far), 0);
  // Only 0 and 255.
  EXPECT_EQ(cv::countNonZero(mask == 0) + cv::countNonZero(mask == 255), width * height);

  // Without the blur the specks do pass the threshold; opening and the area filter must
  // still remove them.
  options.blur_sigma = 0.0;
  const cv::Mat mask_noblur = ExtractForeground(image, background, options);
  EXPECT_GT(IoU(mask_noblur, truth), 0.95);
  EXPECT_EQ(cv::countNonZero(mask_noblur & ~far), 0);
  // ... and with neither opening nor area filter they show up (the test can detect them).
  options.open_radius = 0;
  options.min_area_fraction = 0.0;
  const cv::Mat raw = ExtractForeground(image, background, options);
  EXPECT_GT(cv::countNonZero(raw & ~far), 50);
}

TEST(ExtractForegroundTest, ValidatesInputs) {
  const ForegroundOptions options;
  const cv::Mat a(10, 10, CV_8UC3, cv::Scalar::all(0));
  EXPECT_THROW(ExtractForeground(a, cv::Mat(10, 11, CV_8UC3), options), std::invalid_argument);
  EXPECT_THROW(ExtractForeground(a, cv::Mat(10, 10, CV_8UC1), options), std::invalid_argument);
  EXPECT_THROW(ExtractForeground(cv::Mat(10, 10, CV_32FC3), a, options), std::invalid_argument);
  EXPECT_THROW(ExtractForeground(cv::Mat(), cv::Mat(), options), std::invalid_argument);
  EXPECT_NO_THROW(ExtractForeground(a, a, options));
  EXPECT_EQ(cv::countNonZero(ExtractForeground(a, a, options)), 0);
}

// ExtractForeground as it was before ForegroundExtractor: the reference for bit-identity.
cv::Mat ReferenceForeground(const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                            const ForegroundOptions& options) {
  cv::Mat image, background;
  if (options.blur_sigma > 0.0) {
    cv::GaussianBlur(image_bgr, image, cv::Size(0, 0), options.blur_sigma);
    cv::GaussianBlur(background_bgr, background, cv::Size(0, 0), options.blur_sigma);
  } else {
    image = image_bgr;
    background = background_bgr;
  }
  cv::Mat diff;
  cv::absdiff(image, background, diff);
  std::vector<cv::Mat> planes;
  cv::split(diff, planes);
  cv::Mat max_diff = cv::max(cv::max(planes[0], planes[1]), planes[2]);
  cv::Mat mask;
  cv::threshold(max_diff, mask, options.threshold, 255, cv::THRESH_BINARY);
  auto kernel = [](int r) {
    return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1));
  };
  if (options.open_radius > 0) {
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN, kernel(options.open_radius));
  }
  if (options.close_radius > 0) {
    cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, kernel(options.close_radius));
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int largest = 0;
  for (int i = 1; i < n; ++i) largest = std::max(largest, stats.at<int>(i, cv::CC_STAT_AREA));
  std::vector<uint8_t> keep(static_cast<size_t>(std::max(n, 1)), 0);
  for (int i = 1; i < n; ++i) {
    keep[i] = stats.at<int>(i, cv::CC_STAT_AREA) >= options.min_area_fraction * largest ? 255 : 0;
  }
  cv::Mat result(mask.size(), CV_8U);
  for (int y = 0; y < result.rows; ++y) {
    const int* l = labels.ptr<int>(y);
    uint8_t* r = result.ptr<uint8_t>(y);
    for (int x = 0; x < result.cols; ++x) r[x] = keep[l[x]];
  }
  return result;
}

bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

// A textured background and frames with a moving blob, small specks, noise and a blob at the
// image border, all different per frame.
struct ForegroundScene {
  cv::Mat background;
  explicit ForegroundScene(int width, int height, int seed) {
    cv::RNG rng(seed);
    background.create(height, width, CV_8UC3);
    rng.fill(background, cv::RNG::UNIFORM, cv::Scalar::all(40), cv::Scalar::all(160));
    cv::GaussianBlur(background, background, cv::Size(0, 0), 2.0);
  }
  cv::Mat Frame(int k) const {
    cv::RNG rng(1000 + k);
    cv::Mat image = background.clone();
    cv::Mat noise(image.size(), CV_8UC3);
    rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(6));
    image += noise;
    const int w = image.cols, h = image.rows;
    cv::ellipse(image, {w / 3 + 3 * k, h / 2}, {w / 6, h / 3}, 10 * k, 0, 360,
                cv::Scalar(30, 200, 230), cv::FILLED);
    cv::circle(image, {w - 5, h / 4 + k}, 12, cv::Scalar(200, 30, 30), cv::FILLED);  // border
    for (int i = 0; i < 40; ++i) {
      const cv::Point p(rng.uniform(0, w - 3), rng.uniform(0, h - 3));
      cv::rectangle(image, p, p + cv::Point(rng.uniform(0, 3), rng.uniform(0, 3)),
                    cv::Scalar(255, 0, 255), cv::FILLED);
    }
    return image;
  }
};

TEST(ForegroundExtractorTest, EqualsExtractForegroundFrameAfterFrame) {
  // Widths that are and are not multiples of the SIMD width.
  for (const cv::Size size : {cv::Size(656, 490), cv::Size(97, 61)}) {
    const ForegroundScene scene(size.width, size.height, 5), other(size.width, size.height, 6);
    ForegroundOptions options;
    ForegroundExtractor extractor;
    for (int k = 0; k < 6; ++k) {
      // Frames 3 and 4 come with another background (the blur is made anew), frame 5 with the
      // first one again.
      const cv::Mat& background = (k == 3 || k == 4) ? other.background : scene.background;
      const cv::Mat image = scene.Frame(k);
      const cv::Mat got = extractor.Extract(image, background, options);
      const cv::Mat want = ReferenceForeground(image, background, options);
      ASSERT_TRUE(SameBytes(got, want)) << size << " frame " << k;
      ASSERT_TRUE(SameBytes(ExtractForeground(image, background, options), want));
      EXPECT_GT(cv::countNonZero(want), size.area() / 20);
    }
    // A background changed in place (same buffer, one pixel different) is noticed too.
    cv::Mat background = scene.background.clone();
    const cv::Mat image = scene.Frame(1);
    extractor.Extract(image, background, options);
    background(cv::Rect(size.width / 3, size.height / 2, 8, 8)) = cv::Scalar(0, 0, 0);
    EXPECT_TRUE(SameBytes(extractor.Extract(image, background, options),
                          ReferenceForeground(image, background, options)));
  }
}

TEST(ForegroundExtractorTest, EqualsExtractForegroundForOtherOptionsAndInputs) {
  const ForegroundScene scene(203, 150, 8);
  const cv::Mat image = scene.Frame(2);
  std::vector<ForegroundOptions> variants(6);
  variants[1].blur_sigma = 0.0;
  variants[2].open_radius = 0, variants[2].min_area_fraction = 0.0;
  variants[3].close_radius = 0, variants[3].blur_sigma = 2.5;
  variants[4].threshold = 12.5, variants[4].min_area_fraction = 0.5;
  variants[5].threshold = 300;  // nothing passes: an empty mask
  for (size_t v = 0; v < variants.size(); ++v) {
    ForegroundExtractor extractor;
    for (int repeat = 0; repeat < 2; ++repeat) {
      EXPECT_TRUE(SameBytes(extractor.Extract(image, scene.background, variants[v]),
                            ReferenceForeground(image, scene.background, variants[v])))
          << "variant " << v;
    }
  }
  EXPECT_EQ(cv::countNonZero(ForegroundExtractor().Extract(image, scene.background, variants[5])),
            0);
  // One extractor through all the variants: a changed blur_sigma makes the blur anew.
  ForegroundExtractor shared;
  for (size_t v = 0; v < variants.size(); ++v) {
    EXPECT_TRUE(SameBytes(shared.Extract(image, scene.background, variants[v]),
                          ReferenceForeground(image, scene.background, variants[v])))
        << "variant " << v;
  }
  // Everything foreground (the mask's box is the whole image), and inputs that are sub-views
  // of larger images (rows not contiguous).
  const cv::Mat white(150, 203, CV_8UC3, cv::Scalar::all(255));
  EXPECT_TRUE(SameBytes(ForegroundExtractor().Extract(white, scene.background, ForegroundOptions()),
                        ReferenceForeground(white, scene.background, ForegroundOptions())));
  const ForegroundScene big(260, 190, 9);
  const cv::Rect roi(17, 11, 203, 150);
  const cv::Mat sub_image = big.Frame(3)(roi), sub_background = big.background(roi);
  ASSERT_FALSE(sub_image.isContinuous());
  EXPECT_TRUE(
      SameBytes(ForegroundExtractor().Extract(sub_image, sub_background, ForegroundOptions()),
                ReferenceForeground(sub_image, sub_background, ForegroundOptions())));
  // A background sub-view whose surroundings change (its blur reads them) is blurred anew.
  ForegroundOptions wide;  // a blur that reaches far, nothing that removes a thin strip
  wide.blur_sigma = 3.0, wide.open_radius = 0, wide.min_area_fraction = 0.0;
  ForegroundExtractor reused;
  cv::Mat parent = big.background.clone();
  const cv::Mat view = parent(roi);
  const cv::Mat before = reused.Extract(sub_image, view, wide);
  parent(cv::Rect(roi.x - 8, roi.y, 8, roi.height)) = cv::Scalar::all(255);
  const cv::Mat after = reused.Extract(sub_image, view, wide);
  EXPECT_TRUE(SameBytes(after, ReferenceForeground(sub_image, view, wide)));
  EXPECT_FALSE(SameBytes(after, before));  // the change does show
  // The same checks as ExtractForeground.
  ForegroundExtractor extractor;
  const ForegroundOptions options;
  EXPECT_THROW(extractor.Extract(image, cv::Mat(10, 11, CV_8UC3), options), std::invalid_argument);
  EXPECT_THROW(extractor.Extract(cv::Mat(), cv::Mat(), options), std::invalid_argument);
  EXPECT_THROW(extractor.Extract(image, cv::Mat(150, 203, CV_8UC1), options),
               std::invalid_argument);
}

// A filled rectangle [x0, x1] x [y0, y1] with vertical stripes inside.
struct RectScene {
  static constexpr int kW = 160, kH = 120, kX0 = 40, kY0 = 30, kX1 = 119, kY1 = 89;
  cv::Mat image, mask;
  RectScene() {
    image = cv::Mat(kH, kW, CV_8UC3, cv::Scalar::all(128));
    mask = cv::Mat::zeros(kH, kW, CV_8U);
    cv::rectangle(mask, cv::Point(kX0, kY0), cv::Point(kX1, kY1), cv::Scalar(255), cv::FILLED);
    for (int x = kX0; x <= kX1; ++x) {
      const int v = ((x - kX0) / 10) % 2 ? 220 : 30;
      cv::line(image, cv::Point(x, kY0), cv::Point(x, kY1), cv::Scalar::all(v));
    }
  }
  // Distance (px, Chebyshev) of a point to the rectangle border.
  static float BorderDistance(const Fragment& f) {
    const float dx = std::min(std::fabs(f.x - kX0), std::fabs(f.x - kX1));
    const float dy = std::min(std::fabs(f.y - kY0), std::fabs(f.y - kY1));
    const bool in_x = f.x >= kX0 - 1 && f.x <= kX1 + 1, in_y = f.y >= kY0 - 1 && f.y <= kY1 + 1;
    if (in_x && in_y) return std::min(dx, dy);
    return 1e9f;
  }
};

TEST(ExtractEdgeFragmentsTest, SilhouetteOnBorderWithTangentOrientation) {
  const RectScene scene;
  EdgeOptions options;
  options.appearance = false;
  options.max_fragments = 100000;
  const std::vector<Fragment> frags = ExtractEdgeFragments(scene.image, scene.mask, options);
  // The boundary of an 80x60 rectangle has 2*(80+60)-4 = 276 pixels.
  EXPECT_EQ(frags.size(), 276u);
  int vertical = 0, horizontal = 0;
  for (const Fragment& f : frags) {
    EXPECT_EQ(f.link, -1);
    EXPECT_GE(f.theta, 0.f);
    EXPECT_LT(f.theta, static_cast<float>(kPi));
    ASSERT_LE(RectScene::BorderDistance(f), 1.f) << f.x << "," << f.y;
    const bool on_vertical_side =
        (std::fabs(f.x - RectScene::kX0) <= 1 || std::fabs(f.x - RectScene::kX1) <= 1) &&
        f.y > RectScene::kY0 + 4 && f.y < RectScene::kY1 - 4;
    const bool on_horizontal_side =
        (std::fabs(f.y - RectScene::kY0) <= 1 || std::fabs(f.y - RectScene::kY1) <= 1) &&
        f.x > RectScene::kX0 + 4 && f.x < RectScene::kX1 - 4;
    if (on_vertical_side) {
      ++vertical;
      EXPECT_LT(OrientationDistance(f.theta, kPi / 2), 0.2) << f.x << "," << f.y;
    }
    if (on_horizontal_side) {
      ++horizontal;
      EXPECT_LT(OrientationDistance(f.theta, 0.0), 0.2) << f.x << "," << f.y;
    }
  }
  EXPECT_GT(vertical, 90);
  EXPECT_GT(horizontal, 130);
}

TEST(ExtractEdgeFragmentsTest, AppearanceAddsInteriorEdgesAndSubsamples) {
  const RectScene scene;
  EdgeOptions options;
  options.max_fragments = 100000;
  options.appearance = false;
  const std::vector<Fragment> s = ExtractEdgeFragments(scene.image, scene.mask, options);
  for (const Fragment& f : s) ASSERT_LE(RectScene::BorderDistance(f), 1.f);

  options.appearance = true;
  const std::vector<Fragment> sa = ExtractEdgeFragments(scene.image, scene.mask, options);
  ASSERT_GT(sa.size(), s.size());
  // Silhouette fragments come first, identical to the S set.
  for (size_t i = 0; i < s.size(); ++i) {
    EXPECT_EQ(sa[i].x, s[i].x);
    EXPECT_EQ(sa[i].y, s[i].y);
    EXPECT_EQ(sa[i].theta, s[i].theta);
  }
  // Appearance fragments: stripe edges well inside (vertical lines, theta ~ pi/2), never on the
  // silhouette boundary, never outside the dilated mask.
  int interior = 0;
  for (size_t i = s.size(); i < sa.size(); ++i) {
    const Fragment& f = sa[i];
    EXPECT_EQ(f.link, -1);
    EXPECT_GE(f.theta, 0.f);
    EXPECT_LT(f.theta, static_cast<float>(kPi));
    EXPECT_LE(f.x, RectScene::kX1 + options.foreground_dilation);
    EXPECT_GE(f.x, RectScene::kX0 - options.foreground_dilation);
    EXPECT_LE(f.y, RectScene::kY1 + options.foreground_dilation);
    EXPECT_GE(f.y, RectScene::kY0 - options.foreground_dilation);
    for (const Fragment& b : s) ASSERT_FALSE(b.x == f.x && b.y == f.y);
    if (RectScene::BorderDistance(f) > 3.f) {
      ++interior;
      EXPECT_LT(OrientationDistance(f.theta, kPi / 2), 0.2) << f.x << "," << f.y;
    }
  }
  // 7 internal stripe transitions, each ~54 interior rows long.
  EXPECT_GT(interior, 7 * 40);

  // Deterministic.
  const std::vector<Fragment> again = ExtractEdgeFragments(scene.image, scene.mask, options);
  ASSERT_EQ(again.size(), sa.size());
  for (size_t i = 0; i < sa.size(); ++i) EXPECT_EQ(again[i].theta, sa[i].theta);

  // max_fragments: even-stride subset of the full list, in order.
  options.max_fragments = 100;
  const std::vector<Fragment> sub = ExtractEdgeFragments(scene.image, scene.mask, options);
  ASSERT_EQ(sub.size(), 100u);
  for (size_t i = 0; i < sub.size(); ++i) {
    const Fragment& ref = sa[i * sa.size() / sub.size()];
    EXPECT_EQ(sub[i].x, ref.x);
    EXPECT_EQ(sub[i].y, ref.y);
    EXPECT_EQ(sub[i].theta, ref.theta);
  }
  // Below the cap nothing is dropped.
  options.max_fragments = static_cast<int>(sa.size());
  EXPECT_EQ(ExtractEdgeFragments(scene.image, scene.mask, options).size(), sa.size());
}

// ExtractEdgeFragments as it was before the gray Sobel went to the edge pixels and the region
// to the foreground's box: the reference for bit-identity.
std::vector<Fragment> ReferenceEdgeFragments(const cv::Mat& image_bgr, const cv::Mat& foreground,
                                             const EdgeOptions& options) {
  const int width = foreground.cols, height = foreground.rows;
  auto kernel = [](int r) {
    return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1));
  };
  auto tangent = [](float gx, float gy) {
    return reference::WrapOrientation(std::atan2(static_cast<double>(gy), static_cast<double>(gx)) +
                                      kPi / 2);
  };
  cv::Mat binary = foreground > 0;
  cv::Mat padded;
  cv::copyMakeBorder(binary, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(padded, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE, cv::Point(-1, -1));
  cv::Mat mask_f;
  binary.convertTo(mask_f, CV_32F, 1.0 / 255.0);
  if (options.mask_smoothing_sigma > 0.0) {
    cv::GaussianBlur(mask_f, mask_f, cv::Size(0, 0), options.mask_smoothing_sigma);
  }
  cv::Mat mgx, mgy;
  cv::Sobel(mask_f, mgx, CV_32F, 1, 0, 3);
  cv::Sobel(mask_f, mgy, CV_32F, 0, 1, 3);
  cv::Mat on_boundary = cv::Mat::zeros(height, width, CV_8U);
  std::vector<Fragment> fragments;
  for (const auto& contour : contours) {
    for (const cv::Point& p : contour) {
      if (p.x < 0 || p.y < 0 || p.x >= width || p.y >= height) continue;
      uint8_t& seen = on_boundary.at<uint8_t>(p.y, p.x);
      if (seen) continue;
      seen = 255;
      fragments.push_back({static_cast<float>(p.x), static_cast<float>(p.y),
                           tangent(mgx.at<float>(p.y, p.x), mgy.at<float>(p.y, p.x)), -1});
    }
  }
  if (options.appearance) {
    cv::Mat gray;
    if (image_bgr.channels() == 3) {
      cv::cvtColor(image_bgr, gray, cv::COLOR_BGR2GRAY);
    } else {
      gray = image_bgr;
    }
    cv::Mat edges;
    cv::Canny(gray, edges, options.canny_low, options.canny_high);
    cv::Mat region = binary;
    if (options.foreground_dilation > 0) {
      cv::dilate(binary, region, kernel(options.foreground_dilation));
    }
    cv::Mat ggx, ggy;
    cv::Sobel(gray, ggx, CV_32F, 1, 0, 3);
    cv::Sobel(gray, ggy, CV_32F, 0, 1, 3);
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        if (!edges.at<uint8_t>(y, x) || !region.at<uint8_t>(y, x) ||
            on_boundary.at<uint8_t>(y, x)) {
          continue;
        }
        fragments.push_back({static_cast<float>(x), static_cast<float>(y),
                             tangent(ggx.at<float>(y, x), ggy.at<float>(y, x)), -1});
      }
    }
  }
  const int64_t n = static_cast<int64_t>(fragments.size());
  const int64_t max_n = options.max_fragments;
  if (max_n >= 0 && n > max_n) {
    std::vector<Fragment> kept;
    for (int64_t i = 0; i < max_n; ++i)
      kept.push_back(fragments[static_cast<size_t>(i * n / max_n)]);
    fragments.swap(kept);
  }
  return fragments;
}

void ExpectSameFragments(const std::vector<Fragment>& got, const std::vector<Fragment>& want,
                         const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < got.size(); ++i) {
    ASSERT_TRUE(Bits(got[i].x) == Bits(want[i].x) && Bits(got[i].y) == Bits(want[i].y) &&
                Bits(got[i].theta) == Bits(want[i].theta) && got[i].link == want[i].link)
        << what << ": fragment " << i << " (" << got[i].x << ", " << got[i].y << ", "
        << got[i].theta << ") vs (" << want[i].x << ", " << want[i].y << ", " << want[i].theta
        << ")";
  }
}

TEST(ExtractEdgeFragmentsTest, EqualsTheReferenceBitForBit) {
  // A textured person on a textured background, through the real foreground.
  const ForegroundScene scene(240, 180, 12);
  for (int k = 0; k < 3; ++k) {
    const cv::Mat image = scene.Frame(k);
    const cv::Mat mask = ExtractForeground(image, scene.background, ForegroundOptions());
    for (const bool appearance : {true, false}) {
      for (const int max_fragments : {100000, 1000, 37}) {
        EdgeOptions options;
        options.appearance = appearance;
        options.max_fragments = max_fragments;
        const std::string what = "frame " + std::to_string(k) + (appearance ? " SA" : " S") +
                                 " max " + std::to_string(max_fragments);
        ExpectSameFragments(ExtractEdgeFragments(image, mask, options),
                            ReferenceEdgeFragments(image, mask, options), what);
      }
    }
  }
  // A foreground and stripes touching every image border (the reflected Sobel there), a gray
  // input that is a sub-view, no dilation, another smoothing.
  cv::Mat big(130, 170, CV_8UC1);
  cv::RNG rng(4);
  rng.fill(big, cv::RNG::UNIFORM, 0, 256);
  for (int x = 0; x < big.cols; x += 9) big.colRange(x, std::min(x + 4, big.cols)) = 240;
  const cv::Mat gray = big(cv::Rect(5, 5, 150, 110));
  ASSERT_FALSE(gray.isContinuous());
  cv::Mat mask = cv::Mat::zeros(gray.size(), CV_8U);
  cv::rectangle(mask, {0, 0}, {60, 109}, cv::Scalar(255), cv::FILLED);
  cv::circle(mask, {149, 50}, 30, cv::Scalar(255), cv::FILLED);
  cv::circle(mask, {100, 0}, 12, cv::Scalar(255), cv::FILLED);
  EdgeOptions options;
  options.max_fragments = 100000;
  for (const int dilation : {3, 0, 1}) {
    options.foreground_dilation = dilation;
    options.mask_smoothing_sigma = dilation == 1 ? 0.0 : 1.5;
    ExpectSameFragments(ExtractEdgeFragments(gray, mask, options),
                        ReferenceEdgeFragments(gray, mask, options),
                        "borders, dilation " + std::to_string(dilation));
    cv::Mat bgr;
    cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
    ExpectSameFragments(ExtractEdgeFragments(bgr, mask, options),
                        ReferenceEdgeFragments(bgr, mask, options),
                        "borders BGR, dilation " + std::to_string(dilation));
  }
  // An empty foreground: no fragments, as before.
  ExpectSameFragments(ExtractEdgeFragments(gray, cv::Mat::zeros(gray.size(), CV_8U), options), {},
                      "empty");
}

TEST(ExtractEdgeFragmentsTest, ValidatesInputsAndHandlesImageBorder) {
  EdgeOptions options;
  const cv::Mat image(20, 30, CV_8UC3, cv::Scalar::all(0));
  EXPECT_THROW(ExtractEdgeFragments(image, cv::Mat(20, 31, CV_8U), options), std::invalid_argument);
  EXPECT_THROW(ExtractEdgeFragments(image, cv::Mat(20, 30, CV_32F), options),
               std::invalid_argument);
  EXPECT_TRUE(ExtractEdgeFragments(image, cv::Mat::zeros(20, 30, CV_8U), options).empty());
  // A mask touching the image border still yields its border pixels.
  cv::Mat mask = cv::Mat::zeros(20, 30, CV_8U);
  mask(cv::Rect(0, 0, 10, 5)).setTo(255);
  options.appearance = false;
  const std::vector<Fragment> frags = ExtractEdgeFragments(image, mask, options);
  EXPECT_EQ(frags.size(), static_cast<size_t>(2 * (10 + 5) - 4));
  bool has_origin = false;
  for (const Fragment& f : frags) has_origin |= (f.x == 0.f && f.y == 0.f);
  EXPECT_TRUE(has_origin);
}

}  // namespace
}  // namespace mocap

namespace mocap {
namespace {

// A floor scene for the shadow tests: a background of patches in several colours (a floor is
// not grey), sensor noise of `sigma` grey levels on both images. `image` gets a cast shadow,
// the background darkened by `factor` with its chromaticity kept, in `shadow` (CV_8U, 255).
struct ShadowScene {
  cv::Mat background, image, shadow;
};

cv::Mat AddNoise(const cv::Mat& bgr, double sigma, cv::RNG* rng) {
  cv::Mat f, noise(bgr.size(), CV_32FC3), out;
  bgr.convertTo(f, CV_32FC3);
  rng->fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(sigma));
  f += noise;
  f.convertTo(out, CV_8UC3);
  return out;
}

ShadowScene MakeShadowScene(double factor, double sigma, uint64_t seed) {
  const int width = 240, height = 180;
  cv::RNG rng(seed);
  cv::Mat clean(height, width, CV_8UC3);
  const cv::Scalar colours[] = {{90, 120, 150}, {140, 140, 135}, {60, 110, 90}, {170, 150, 200}};
  for (int by = 0; by < height; by += 30) {
    for (int bx = 0; bx < width; bx += 40) {
      cv::rectangle(clean, cv::Rect(bx, by, 40, 30), colours[(bx / 40 + by / 30) % 4], cv::FILLED);
    }
  }
  ShadowScene s;
  s.shadow = cv::Mat::zeros(height, width, CV_8U);
  cv::ellipse(s.shadow, cv::Point(150, 130), cv::Size(70, 25), 10, 0, 360, cv::Scalar(255),
              cv::FILLED);
  cv::Mat shadowed = clean.clone();
  cv::Mat darker;
  clean.convertTo(darker, CV_8UC3, factor);  // the same colour, only darker
  darker.copyTo(shadowed, s.shadow);
  s.background = AddNoise(clean, sigma, &rng);
  s.image = AddNoise(shadowed, sigma, &rng);
  return s;
}

// The acceptance test of issue 12: a shadow cast on the floor is not foreground.
TEST(ExtractForegroundTest, SuppressedShadowOnTheFloorIsNotForeground) {
  for (const double factor : {0.55, 0.6, 0.7}) {
    const ShadowScene s = MakeShadowScene(factor, 4.0, 7);
    ForegroundOptions options;
    ASSERT_EQ(options.shadows, ShadowHandling::kKeep);  // the paper's behaviour by default
    const int area = cv::countNonZero(s.shadow);
    // Kept, most of the shadow passes the threshold (so the test can see the difference) ...
    EXPECT_GT(cv::countNonZero(ExtractForeground(s.image, s.background, options) & s.shadow),
              area / 2)
        << factor;
    // ... suppressed, none of it.
    options.shadows = ShadowHandling::kSuppress;
    EXPECT_EQ(cv::countNonZero(ExtractForeground(s.image, s.background, options)), 0) << factor;
  }
}

// Darker than the floor is not enough to be a shadow: darker than shadow_alpha_low, or of
// another chromaticity, stays foreground; brighter with the same chromaticity is a highlight.
TEST(ExtractForegroundTest, ShadowTestKeepsOtherColoursAndDropsHighlights) {
  ShadowScene s = MakeShadowScene(0.6, 4.0, 11);
  cv::Mat person = cv::Mat::zeros(s.image.size(), CV_8U);
  // A person standing in their shadow: dark blue trousers, darker than every floor patch they
  // cover (brightness distortion alpha 0.39-0.71, mostly inside the shadow range [0.5, 1)), so
  // only the chromaticity tells them from a shadow.
  const cv::Rect trousers(100, 40, 40, 100);
  s.image(trousers).setTo(cv::Scalar(110, 60, 40));
  person(trousers).setTo(255);
  // Shoes far darker than any shadow (alpha < shadow_alpha_low), of the floor's colour.
  const cv::Rect shoes(100, 140, 40, 12);
  s.background(shoes).convertTo(s.image(shoes), CV_8UC3, 0.3);
  person(shoes).setTo(255);
  // A highlight: a lamp's reflection, the floor brighter by 25 %.
  const cv::Rect highlight(10, 10, 50, 40);
  s.background(highlight).convertTo(s.image(highlight), CV_8UC3, 1.25);

  ForegroundOptions options;
  options.shadows = ShadowHandling::kSuppress;
  options.highlight_alpha_high = 1.3;
  const cv::Mat mask = ExtractForeground(s.image, s.background, options);
  cv::Mat eroded;  // the person without its 2 px rim (blurred into the floor)
  cv::erode(person, eroded, EllipseKernelForTest(2));
  EXPECT_EQ(cv::countNonZero(eroded & ~mask), 0);
  cv::Mat near_person;  // the blur and the closing (radius 3) may join the person's rim
  cv::dilate(person, near_person, EllipseKernelForTest(4));
  EXPECT_EQ(cv::countNonZero(mask & s.shadow & ~near_person), 0);
  EXPECT_EQ(cv::countNonZero(mask(highlight)), 0);
  // Kept, the highlight and the shadow are foreground (the test can tell).
  options.shadows = ShadowHandling::kKeep;
  const cv::Mat kept = ExtractForeground(s.image, s.background, options);
  EXPECT_GT(cv::countNonZero(kept(highlight)), highlight.area() / 2);
  // A narrower brightness range makes the same highlight foreground again.
  options.shadows = ShadowHandling::kSuppress;
  options.highlight_alpha_high = 1.1;
  EXPECT_GT(cv::countNonZero(ExtractForeground(s.image, s.background, options)(highlight)),
            highlight.area() / 2);
}

// Static props: an object that is not in the background image (a chair brought in) is never
// foreground where the ignore mask covers it, even beside the person, whose pixels stay.
TEST(ExtractForegroundTest, IgnoredPixelsAreNeverForeground) {
  cv::RNG rng(5);
  cv::Mat background(150, 200, CV_8UC3, cv::Scalar(100, 110, 120));
  background = AddNoise(background, 4.0, &rng);
  cv::Mat image = AddNoise(cv::Mat(150, 200, CV_8UC3, cv::Scalar(100, 110, 120)), 4.0, &rng);
  const cv::Rect person(60, 20, 40, 110), chair(101, 60, 60, 70);  // 1 px apart
  image(person).setTo(cv::Scalar(30, 200, 230));
  image(chair).setTo(cv::Scalar(200, 40, 40));
  cv::Mat ignore = cv::Mat::zeros(150, 200, CV_8U);
  ignore(chair).setTo(255);
  for (const ShadowHandling shadows : {ShadowHandling::kKeep, ShadowHandling::kSuppress}) {
    ForegroundOptions options;
    options.shadows = shadows;
    // Without the mask the chair is foreground (as large as the person, so not dropped).
    EXPECT_GT(cv::countNonZero(ExtractForeground(image, background, options)(chair)),
              chair.area() / 2);
    const cv::Mat mask = ExtractForeground(image, background, options, ignore);
    EXPECT_EQ(cv::countNonZero(mask & ignore), 0);  // not even the closing's bridge
    EXPECT_GT(cv::countNonZero(mask(person)), person.area() * 95 / 100);
    // ForegroundExtractor and CameraFeatureExtractors take the same mask.
    ForegroundExtractor extractor;
    EXPECT_EQ(cv::norm(extractor.Extract(image, background, options, nullptr, ignore), mask,
                       cv::NORM_INF),
              0.0);
    CameraFeatureExtractors features;
    EXPECT_EQ(
        cv::norm(features.Foreground(0, image, background, options, ignore), mask, cv::NORM_INF),
        0.0);
  }
  // A mask of another size or type is an error that says so.
  const ForegroundOptions options;
  try {
    ExtractForeground(image, background, options, cv::Mat::zeros(150, 199, CV_8U));
    ADD_FAILURE() << "no error for a 199x150 mask";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("199x150"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ExtractForeground(image, background, options, cv::Mat::zeros(150, 200, CV_32F)),
               std::invalid_argument);
}

// Sensor noise alone leaves no speckle: at sigma 16 grey levels on both images (4x the
// synthesizer's default), the blur, the opening and the area filter leave 0 foreground pixels
// with and without the shadow test; without all three the test sees the speckle.
TEST(ExtractForegroundTest, SensorNoiseLeavesNoSpeckle) {
  const ShadowScene s = MakeShadowScene(1.0, 16.0, 3);  // factor 1: no shadow
  for (const ShadowHandling shadows : {ShadowHandling::kKeep, ShadowHandling::kSuppress}) {
    ForegroundOptions options;
    options.shadows = shadows;
    EXPECT_EQ(cv::countNonZero(ExtractForeground(s.image, s.background, options)), 0);
  }
  ForegroundOptions raw;
  raw.blur_sigma = 0;
  raw.open_radius = 0;
  raw.min_area_fraction = 0;
  EXPECT_GT(cv::countNonZero(ExtractForeground(s.image, s.background, raw)), 100);
}

// Regression: the blur used to write into the caller's images through a shared cv::Mat header.
TEST(ExtractForeground, LeavesItsInputsUntouched) {
  cv::Mat image(60, 80, CV_8UC3), background(60, 80, CV_8UC3);
  cv::randu(image, 0, 255);
  cv::randu(background, 0, 255);
  const cv::Mat image_copy = image.clone(), background_copy = background.clone();
  ForegroundOptions options;
  options.blur_sigma = 1.5;
  ExtractForeground(image, background, options);
  EXPECT_EQ(cv::norm(image, image_copy, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(background, background_copy, cv::NORM_INF), 0.0);
}

// Per camera and concurrently, frame after frame (the working memory reused): each camera's
// foreground, fragments and transform equal the references of its own images.
TEST(CameraFeatureExtractorTest, EqualsTheReferencesPerCameraConcurrently) {
  const int cameras = 3;
  std::vector<ForegroundScene> scenes;
  for (int c = 0; c < cameras; ++c) scenes.emplace_back(180, 140, 40 + c);
  const ForegroundOptions fg_options;
  const EdgeOptions edge_options;
  DistanceTransformOptions dt_options;
  dt_options.orientations = 12;
  dt_options.truncation = 15;
  CameraFeatureExtractors extractors;
  std::vector<DirectionalDistanceTransform> kept(cameras);  // frame 1's, alive during frame 2
  for (int frame = 0; frame < 4; ++frame) {
    std::vector<cv::Mat> masks(cameras);
    std::vector<std::vector<Fragment>> fragments(cameras);
    std::vector<DirectionalDistanceTransform> dts(cameras);
    cv::parallel_for_(cv::Range(0, cameras), [&](const cv::Range& range) {
      for (int c = range.start; c < range.end; ++c) {
        const cv::Mat image = scenes[c].Frame(frame);
        masks[c] = extractors.Foreground(c, image, scenes[c].background, fg_options);
        fragments[c] = extractors.EdgeFragments(image, masks[c], edge_options);
        dts[c] = extractors.DistanceTransform(c, fragments[c], image.cols, image.rows, dt_options);
      }
    });
    if (frame == 1) kept = dts;
    for (int c = 0; c < cameras; ++c) {
      const std::string what = "camera " + std::to_string(c) + " frame " + std::to_string(frame);
      const cv::Mat image = scenes[c].Frame(frame);
      const cv::Mat mask = ReferenceForeground(image, scenes[c].background, fg_options);
      ASSERT_TRUE(SameBytes(masks[c], mask)) << what;
      const std::vector<Fragment> want = ReferenceEdgeFragments(image, mask, edge_options);
      ExpectSameFragments(fragments[c], want, what);
      const reference::DirectionalDT ref(want, image.cols, image.rows, dt_options);
      for (int y = -1; y <= image.rows; ++y) {
        for (int x = -1; x <= image.cols; ++x) {
          for (int q = 0; q < dt_options.orientations; ++q) {
            const float theta = static_cast<float>((q + 0.5) * kPi / dt_options.orientations);
            ASSERT_EQ(Bits(dts[c].Lookup(x, y, theta)), Bits(ref.Lookup(x, y, theta)))
                << what << " x=" << x << " y=" << y << " q=" << q;
          }
        }
      }
    }
  }
  // A transform still held (frame 1's) keeps its values while later frames are built.
  for (int c = 0; c < cameras; ++c) {
    const cv::Mat image = scenes[c].Frame(1);
    const std::vector<Fragment> want = ReferenceEdgeFragments(
        image, ReferenceForeground(image, scenes[c].background, fg_options), edge_options);
    const reference::DirectionalDT ref(want, image.cols, image.rows, dt_options);
    for (int y = 0; y < image.rows; y += 2) {
      for (int x = 0; x < image.cols; x += 2) {
        const float theta = static_cast<float>((y % 12 + 0.5) * kPi / 12);
        ASSERT_EQ(Bits(kept[c].Lookup(x, y, theta)), Bits(ref.Lookup(x, y, theta)));
      }
    }
  }
  EXPECT_THROW(extractors.Foreground(-1, scenes[0].Frame(0), scenes[0].background, fg_options),
               std::invalid_argument);
}

// One workspace through images of other sizes, options and contents, in turn: what it holds from
// a call never shows in the next one's result.
TEST(FeatureWorkspaceTest, ReusedAcrossSizesAndOptions) {
  FeatureWorkspace work;
  ForegroundExtractor extractor;
  const ForegroundScene a(200, 150, 51), b(131, 97, 52);
  EdgeOptions sa, s;
  s.appearance = false;
  ForegroundOptions no_blur;
  no_blur.blur_sigma = 0, no_blur.close_radius = 0;
  for (int k = 0; k < 6; ++k) {
    const ForegroundScene& scene = k % 2 ? b : a;
    const ForegroundOptions& fg_options = k % 3 == 2 ? no_blur : ForegroundOptions();
    const EdgeOptions& edge_options = k % 3 == 1 ? s : sa;
    const cv::Mat image = scene.Frame(k);
    const cv::Mat mask = extractor.Extract(image, scene.background, fg_options, &work);
    const cv::Mat want = ReferenceForeground(image, scene.background, fg_options);
    ASSERT_TRUE(SameBytes(mask, want)) << "call " << k;
    ExpectSameFragments(ExtractEdgeFragments(image, mask, edge_options, &work),
                        ReferenceEdgeFragments(image, want, edge_options),
                        "call " + std::to_string(k));
  }
}

}  // namespace
}  // namespace mocap
