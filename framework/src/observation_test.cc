// Tests for observation features: foreground, edge fragments and the directional DT.
#include "mocap/observation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>
#include <vector>

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;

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

}  // namespace
}  // namespace mocap
