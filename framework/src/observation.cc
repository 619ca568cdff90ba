// Observation features (docs/method.md §3): background subtraction, oriented edge fragments and the
// FDCM-style directional distance transform.
#include "mocap/observation.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string SizeString(const cv::Mat& m) {
  return std::to_string(m.cols) + "x" + std::to_string(m.rows);
}

// Maps any angle to [0, pi) as a float. The float cast can round a double just below pi up to
// float(pi) > pi, which would break the [0, pi) invariant, so that case folds to 0 (= pi mod pi).
float WrapOrientation(double theta) {
  double t = std::fmod(theta, kPi);
  if (t < 0.0) t += kPi;
  float f = static_cast<float>(t);
  if (!(f < static_cast<float>(kPi))) f = 0.f;  // also catches NaN
  return f;
}

// Nearest-pixel rounding used by both the transform and its lookup (round half up), so a
// fragment and a model point at the same position always hit the same pixel.
double RoundPixel(double v) { return std::floor(v + 0.5); }

cv::Mat EllipseKernel(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

// Tangent orientation from a gradient: the gradient is normal to the edge, the tangent is
// rotated by pi/2, and only the undirected line matters (mod pi).
float TangentFromGradient(float gx, float gy) {
  return WrapOrientation(std::atan2(static_cast<double>(gy), static_cast<double>(gx)) + kPi / 2);
}

// cv::Sobel(gray, CV_32F, 1, 0, 3) and (0, 1, 3) at single pixels of an 8-bit image. The
// filters' sums of at most 4 * 255 are integers, exact in float whatever the order of the
// additions, so these are the same floats as the full images. Like cv::Sobel, a sub-view's
// neighbours beyond its edges come from the image it is part of; the default border
// (reflect-101) applies beyond that image only.
class SobelAt {
 public:
  explicit SobelAt(const cv::Mat& gray) : gray_(gray) { gray.locateROI(whole_, offset_); }
  void operator()(int x, int y, float* gx, float* gy) const {
    const int xl = Col(x - 1), xr = Col(x + 1);
    const uint8_t* up = Row(y - 1);
    const uint8_t* mid = Row(y);
    const uint8_t* down = Row(y + 1);
    *gx = static_cast<float>((up[xr] - up[xl]) + 2 * (mid[xr] - mid[xl]) + (down[xr] - down[xl]));
    *gy = static_cast<float>((down[xl] - up[xl]) + 2 * (down[x] - up[x]) + (down[xr] - up[xr]));
  }

 private:
  // Column x of the view, possibly outside it (then inside the whole image).
  int Col(int x) const {
    return cv::borderInterpolate(offset_.x + x, whole_.width, cv::BORDER_REFLECT_101) - offset_.x;
  }
  const uint8_t* Row(int y) const {
    const int r =
        cv::borderInterpolate(offset_.y + y, whole_.height, cv::BORDER_REFLECT_101) - offset_.y;
    return gray_.data + static_cast<ptrdiff_t>(r) * static_cast<ptrdiff_t>(gray_.step[0]);
  }
  const cv::Mat& gray_;
  cv::Size whole_;
  cv::Point offset_;
};

// dst[x] = min(dst[x], src[x] + step): one relaxation step between neighbouring channels.
// Explicit SIMD because -O2 does not vectorise this loop; min and add are exact IEEE
// operations, so the SIMD body and the scalar tail give the same bits as a scalar loop.
void RelaxRow(float* dst, const float* src, int width, float step) {
  int x = 0;
#if CV_SIMD128
  const cv::v_float32x4 vstep = cv::v_setall_f32(step);
  for (; x + 4 <= width; x += 4) {
    cv::v_store(dst + x, cv::v_min(cv::v_load(dst + x), cv::v_load(src + x) + vstep));
  }
#endif
  for (; x < width; ++x) dst[x] = std::min(dst[x], src[x] + step);
}

// dst[x] = min(dst[x], src[x]).
void MinRow(float* dst, const float* src, int width) {
  int x = 0;
#if CV_SIMD128
  for (; x + 4 <= width; x += 4) {
    cv::v_store(dst + x, cv::v_min(cv::v_load(dst + x), cv::v_load(src + x)));
  }
#endif
  for (; x < width; ++x) dst[x] = std::min(dst[x], src[x]);
}

// RelaxRow that also tells whether any value was lowered.
bool RelaxRowLowered(float* dst, const float* src, int width, float step) {
  int x = 0;
  bool lowered = false;
#if CV_SIMD128
  const cv::v_float32x4 vstep = cv::v_setall_f32(step);
  cv::v_float32x4 any = cv::v_setzero_f32();
  for (; x + 4 <= width; x += 4) {
    const cv::v_float32x4 d = cv::v_load(dst + x);
    const cv::v_float32x4 m = cv::v_min(d, cv::v_load(src + x) + vstep);
    any = any | (m < d);
    cv::v_store(dst + x, m);
  }
  lowered = cv::v_check_any(cv::v_reinterpret_as_s32(any));
#endif
  for (; x < width; ++x) {
    const float m = std::min(dst[x], src[x] + step);
    lowered |= m < dst[x];
    dst[x] = m;
  }
  return lowered;
}

// Orientation relaxation of one pixel row: rows[q] = block + q * width, in place,
//   DT3(x, q) = min_q' chain(DT_q'(x), circdist(q, q')),  chain(v, k) = v + step + ... + step
// (k float additions, left to right). FDCM's LMDistanceImage::UpdateCosts gets it with four
// passes over q (forward with the wrap Q-1 -> 0 twice, then backward twice), min(dst, src +
// step) each; every value such passes produce is a chain along some walk over the channels,
// and since rounding is monotonic, min(a, b) + step = min(a + step, b + step) and a longer walk
// never gives less, so their result is exactly the min over shortest circular paths, which is
// what these fewer passes produce as well (same floats):
//  * a forward pass 0 -> Q-1, then its continuation over the wrap, Q-1 -> 0 -> 1 -> ..., which
//    a shortest path follows for at most floor(Q/2) steps, and which can stop at the first
//    channel row it leaves unchanged (the passes beyond would then repeat the forward pass);
//  * the same backwards.
// FDCM's final clamp at tau is a no-op: every DT_q is <= tau and the passes only lower values.
void RelaxChannels(float* block, int q_count, int width, float step) {
  if (q_count == 1) return;  // circdist is always 0
  auto row = [&](int q) { return block + static_cast<size_t>(q) * width; };
  const int wrap_steps = q_count / 2;
  for (int q = 1; q < q_count; ++q) RelaxRow(row(q), row(q - 1), width, step);
  for (int k = 0; k < wrap_steps; ++k) {
    const int q = k, prev = k == 0 ? q_count - 1 : k - 1;
    if (!RelaxRowLowered(row(q), row(prev), width, step)) break;
  }
  for (int q = q_count - 2; q >= 0; --q) RelaxRow(row(q), row(q + 1), width, step);
  for (int k = 0; k < wrap_steps; ++k) {
    const int q = q_count - 1 - k, next = k == 0 ? 0 : q + 1;
    if (!RelaxRowLowered(row(q), row(next), width, step)) break;
  }
}

}  // namespace

double OrientationDistance(double theta_a, double theta_b) {
  double d = std::fmod(std::fabs(theta_a - theta_b), kPi);
  return std::min(d, kPi - d);
}

namespace {

void CheckForegroundInputs(const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                           const std::string& who) {
  if (image_bgr.empty() || background_bgr.empty()) {
    throw std::invalid_argument(who + ": image and background must be non-empty");
  }
  if (image_bgr.type() != CV_8UC3 || background_bgr.type() != CV_8UC3) {
    throw std::invalid_argument(who + ": image and background must be CV_8UC3 (BGR)");
  }
  if (image_bgr.size() != background_bgr.size()) {
    throw std::invalid_argument(who + ": image (" + SizeString(image_bgr) + ") and background (" +
                                SizeString(background_bgr) + ") differ in size");
  }
}

bool SamePixels(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  const size_t row_bytes = static_cast<size_t>(a.cols) * a.elemSize();
  for (int y = 0; y < a.rows; ++y) {
    if (std::memcmp(a.ptr(y), b.ptr(y), row_bytes) != 0) return false;
  }
  return true;
}

// out = max over B, G, R of |a - b| (8-bit BGR): absdiff, split and two max in one pass. All
// exact integer operations, so the same bytes.
void MaxAbsDiff(const cv::Mat& a, const cv::Mat& b, cv::Mat* out) {
  out->create(a.size(), CV_8U);
  for (int y = 0; y < a.rows; ++y) {
    const uint8_t* pa = a.ptr<uint8_t>(y);
    const uint8_t* pb = b.ptr<uint8_t>(y);
    uint8_t* po = out->ptr<uint8_t>(y);
    int x = 0;
#if CV_SIMD128
    for (; x + 16 <= a.cols; x += 16) {
      cv::v_uint8x16 a0, a1, a2, b0, b1, b2;
      cv::v_load_deinterleave(pa + 3 * x, a0, a1, a2);
      cv::v_load_deinterleave(pb + 3 * x, b0, b1, b2);
      cv::v_store(po + x, cv::v_max(cv::v_max(cv::v_absdiff(a0, b0), cv::v_absdiff(a1, b1)),
                                    cv::v_absdiff(a2, b2)));
    }
#endif
    for (; x < a.cols; ++x) {
      const int d0 = std::abs(pa[3 * x] - pb[3 * x]);
      const int d1 = std::abs(pa[3 * x + 1] - pb[3 * x + 1]);
      const int d2 = std::abs(pa[3 * x + 2] - pb[3 * x + 2]);
      po[x] = static_cast<uint8_t>(std::max(std::max(d0, d1), d2));
    }
  }
}

// Horprasert et al.'s test on the candidate pixels (mask != 0) of `image` against
// `background` (ForegroundOptions): shadows and highlights are cleared from the mask.
void SuppressShadows(const cv::Mat& image, const cv::Mat& background,
                     const ForegroundOptions& options, cv::Mat* mask) {
  const double alpha_low = options.shadow_alpha_low, alpha_high = options.highlight_alpha_high;
  const double cd2_max = options.chroma_threshold * options.chroma_threshold;
  for (int y = 0; y < mask->rows; ++y) {
    uint8_t* m = mask->ptr<uint8_t>(y);
    const uint8_t* pi = image.ptr<uint8_t>(y);
    const uint8_t* pe = background.ptr<uint8_t>(y);
    for (int x = 0; x < mask->cols; ++x) {
      if (m[x] == 0) continue;
      const double i0 = pi[3 * x], i1 = pi[3 * x + 1], i2 = pi[3 * x + 2];
      const double e0 = pe[3 * x], e1 = pe[3 * x + 1], e2 = pe[3 * x + 2];
      const double ee = e0 * e0 + e1 * e1 + e2 * e2;
      if (ee < 3.0) continue;  // a black background pixel: no chromaticity to compare
      const double alpha = (i0 * e0 + i1 * e1 + i2 * e2) / ee;
      if (alpha < alpha_low || alpha > alpha_high) continue;
      const double d0 = i0 - alpha * e0, d1 = i1 - alpha * e1, d2 = i2 - alpha * e2;
      if (d0 * d0 + d1 * d1 + d2 * d2 <= cd2_max) m[x] = 0;  // shadow or highlight
    }
  }
}

void CheckIgnoreMask(const cv::Mat& ignore, const cv::Mat& image_bgr, const std::string& who) {
  if (ignore.empty()) return;
  if (ignore.type() != CV_8UC1) {
    throw std::invalid_argument(who + ": the ignore mask must be CV_8UC1");
  }
  if (ignore.size() != image_bgr.size()) {
    throw std::invalid_argument(who + ": ignore mask (" + SizeString(ignore) + ") and image (" +
                                SizeString(image_bgr) + ") differ in size");
  }
}

// mask = 0 where ignore != 0.
void ClearIgnored(const cv::Mat& ignore, cv::Mat* mask) {
  if (!ignore.empty()) mask->setTo(0, ignore);
}

}  // namespace

cv::Mat ExtractForeground(const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                          const ForegroundOptions& options, const cv::Mat& ignore) {
  CheckForegroundInputs(image_bgr, background_bgr, "ExtractForeground");
  CheckIgnoreMask(ignore, image_bgr, "ExtractForeground");
  return ForegroundExtractor().Extract(image_bgr, background_bgr, options, nullptr, ignore);
}

cv::Mat ForegroundExtractor::Extract(const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                                     const ForegroundOptions& options, FeatureWorkspace* work,
                                     const cv::Mat& ignore) {
  CheckForegroundInputs(image_bgr, background_bgr, "ForegroundExtractor");
  CheckIgnoreMask(ignore, image_bgr, "ForegroundExtractor");
  FeatureWorkspace local;
  FeatureWorkspace& w = work ? *work : local;

  // Blurring both images before differencing suppresses sensor noise and JPEG artefacts that
  // would otherwise survive the threshold as isolated pixels. Blurred into the extractor's own
  // images: the caller's pixels are never written.
  const cv::Mat* image = &image_bgr;
  const cv::Mat* background = &background_bgr;
  if (options.blur_sigma > 0.0) {
    // A sub-view is blurred every call: its blur reads the surrounding image's pixels, which
    // the comparison would not see.
    cv::Size whole;
    cv::Point offset;
    background_bgr.locateROI(whole, offset);
    const bool whole_image = whole == background_bgr.size();
    if (!whole_image || blurred_background_.empty() || background_sigma_ != options.blur_sigma ||
        !SamePixels(background_bgr, background_)) {
      background_bgr.copyTo(background_);
      background_sigma_ = options.blur_sigma;
      cv::GaussianBlur(background_bgr, blurred_background_, cv::Size(0, 0), options.blur_sigma);
    }
    cv::GaussianBlur(image_bgr, w.blurred_image, cv::Size(0, 0), options.blur_sigma);
    image = &w.blurred_image;
    background = &blurred_background_;
  }

  // Max over B, G, R: a change in any channel counts (chromatic changes at equal brightness).
  MaxAbsDiff(*image, *background, &w.max_diff);
  cv::threshold(w.max_diff, w.mask, options.threshold, 255, cv::THRESH_BINARY);
  // Shadows and highlights are tested before the morphology, so that a shadow neither joins
  // the person's component nor is closed onto it.
  if (options.shadows == ShadowHandling::kSuppress) {
    SuppressShadows(*image, *background, options, &w.mask);
  }
  ClearIgnored(ignore, &w.mask);

  // Opening removes specks smaller than the kernel, closing then fills small holes and gaps.
  if (options.open_radius > 0) {
    cv::morphologyEx(w.mask, w.mask, cv::MORPH_OPEN, EllipseKernel(options.open_radius));
  }
  if (options.close_radius > 0) {
    cv::morphologyEx(w.mask, w.mask, cv::MORPH_CLOSE, EllipseKernel(options.close_radius));
  }
  ClearIgnored(ignore, &w.mask);  // the closing may have grown into an ignored region

  // Keep only components comparable to the largest one (the person, possibly split in parts);
  // small blobs from shadows or moving background are dropped. Every component lies in the
  // bounding box of the mask, so they are labelled there only (the same components, areas and
  // kept pixels; outside it the result is 0), into the workspace's label buffer (a header of
  // the box's shape over it: connectedComponents keeps a matching output as it is).
  cv::Mat result = cv::Mat::zeros(w.mask.size(), CV_8U);
  const cv::Rect box = cv::boundingRect(w.mask);
  if (box.empty()) return result;
  const size_t box_area = static_cast<size_t>(box.area());
  if (w.labels.total() < box_area) w.labels.create(1, static_cast<int>(box_area), CV_32S);
  cv::Mat labels(box.height, box.width, CV_32S, w.labels.data);
  const int n =
      cv::connectedComponentsWithStats(w.mask(box), labels, w.stats, w.centroids, 8, CV_32S);
  int largest = 0;
  for (int i = 1; i < n; ++i) largest = std::max(largest, w.stats.at<int>(i, cv::CC_STAT_AREA));
  std::vector<uint8_t> keep(static_cast<size_t>(std::max(n, 1)), 0);
  for (int i = 1; i < n; ++i) {
    keep[i] = w.stats.at<int>(i, cv::CC_STAT_AREA) >= options.min_area_fraction * largest ? 255 : 0;
  }
  for (int y = 0; y < box.height; ++y) {
    const int* l = labels.ptr<int>(y);
    uint8_t* r = result.ptr<uint8_t>(box.y + y) + box.x;
    for (int x = 0; x < box.width; ++x) r[x] = keep[l[x]];
  }
  return result;
}

std::vector<Fragment> ExtractEdgeFragments(const cv::Mat& image_bgr, const cv::Mat& foreground,
                                           const EdgeOptions& options, FeatureWorkspace* work) {
  if (foreground.empty() || foreground.type() != CV_8UC1) {
    throw std::invalid_argument("ExtractEdgeFragments: foreground must be a non-empty CV_8UC1");
  }
  if (options.appearance) {
    if (image_bgr.type() != CV_8UC3 && image_bgr.type() != CV_8UC1) {
      throw std::invalid_argument("ExtractEdgeFragments: image must be CV_8UC3 (BGR) or CV_8UC1");
    }
    if (image_bgr.size() != foreground.size()) {
      throw std::invalid_argument("ExtractEdgeFragments: image (" + SizeString(image_bgr) +
                                  ") and foreground (" + SizeString(foreground) +
                                  ") differ in size");
    }
  }
  FeatureWorkspace local;
  FeatureWorkspace& w = work ? *work : local;
  const int width = foreground.cols, height = foreground.rows;
  cv::compare(foreground, 0, w.binary, cv::CMP_GT);
  const cv::Mat& binary = w.binary;

  // --- Silhouette fragments: boundary pixels of the mask. ---
  // A 1 px zero border makes regions touching the image border close their contours there
  // regardless of how an OpenCV version treats the outermost row/column (older documentation
  // warns that such contours are clipped); the offset maps points back.
  cv::copyMakeBorder(binary, w.padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  std::vector<std::vector<cv::Point>>& contours = w.contours;
  cv::findContours(w.padded, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE, cv::Point(-1, -1));

  // theta from the gradient of the smoothed mask: the raw mask gradient only takes 8 directions
  // on a staircase boundary, smoothing over ~sigma px averages it into the true normal.
  // (These float filters stay whole-image OpenCV calls: evaluating them at the boundary pixels
  // only would have to reproduce OpenCV's summation order in each of its SIMD paths.)
  cv::Mat& mask_f = w.mask_f;
  binary.convertTo(mask_f, CV_32F, 1.0 / 255.0);
  if (options.mask_smoothing_sigma > 0.0) {
    cv::GaussianBlur(mask_f, mask_f, cv::Size(0, 0), options.mask_smoothing_sigma);
  }
  const cv::Mat& mgx = w.mgx;
  const cv::Mat& mgy = w.mgy;
  cv::Sobel(mask_f, w.mgx, CV_32F, 1, 0, 3);
  cv::Sobel(mask_f, w.mgy, CV_32F, 0, 1, 3);

  // A pixel can occur in several contours (or twice in one, on 1 px wide parts); the set of
  // boundary pixels is what is wanted, so duplicates are dropped (first occurrence kept).
  w.on_boundary.create(height, width, CV_8U);
  w.on_boundary.setTo(0);
  cv::Mat& on_boundary = w.on_boundary;
  std::vector<Fragment> fragments;
  for (const auto& contour : contours) {
    for (const cv::Point& p : contour) {
      if (p.x < 0 || p.y < 0 || p.x >= width || p.y >= height) continue;
      uint8_t& seen = on_boundary.at<uint8_t>(p.y, p.x);
      if (seen) continue;
      seen = 255;
      Fragment f;
      f.x = static_cast<float>(p.x);
      f.y = static_cast<float>(p.y);
      f.theta = TangentFromGradient(mgx.at<float>(p.y, p.x), mgy.at<float>(p.y, p.x));
      fragments.push_back(f);
    }
  }

  // --- Appearance fragments: Canny edges inside the dilated foreground. ---
  if (options.appearance) {
    cv::Mat gray;  // the extractor's own image, or the caller's gray one (never written)
    if (image_bgr.channels() == 3) {
      cv::cvtColor(image_bgr, w.gray, cv::COLOR_BGR2GRAY);
      gray = w.gray;
    } else {
      gray = image_bgr;
    }
    const cv::Mat& edges = w.edges;
    cv::Canny(gray, w.edges, options.canny_low, options.canny_high);
    // Dilation keeps edges just outside a slightly shrunken mask (the person's true outline
    // when the subtraction misses a thin rim) while excluding the background clutter. Only the
    // foreground's bounding box grown by the dilation can be in the region, so it is dilated and
    // scanned there only (a max over the same pixels; outside the box is all 0).
    const int grow = std::max(options.foreground_dilation, 0);
    cv::Rect box = cv::boundingRect(binary);
    if (!box.empty()) {
      box = (box + cv::Point(-grow, -grow) + cv::Size(2 * grow, 2 * grow)) &
            cv::Rect(0, 0, width, height);
    }
    cv::Mat region = binary(box);
    if (options.foreground_dilation > 0 && !box.empty()) {
      cv::dilate(binary(box), w.region, EllipseKernel(options.foreground_dilation));
      region = w.region;
    }
    const SobelAt sobel(gray);
    for (int y = box.y; y < box.y + box.height; ++y) {
      const uint8_t* e = edges.ptr<uint8_t>(y);
      const uint8_t* r = region.ptr<uint8_t>(y - box.y);
      const uint8_t* b = on_boundary.ptr<uint8_t>(y);
      for (int x = box.x; x < box.x + box.width; ++x) {
        if (!e[x] || !r[x - box.x] || b[x]) continue;
        float gx, gy;
        sobel(x, y, &gx, &gy);
        Fragment f;
        f.x = static_cast<float>(x);
        f.y = static_cast<float>(y);
        f.theta = TangentFromGradient(gx, gy);
        fragments.push_back(f);
      }
    }
  }

  // --- Deterministic subsampling to N_obs: element floor(i * n / N) for i < N. ---
  const int64_t n = static_cast<int64_t>(fragments.size());
  const int64_t max_n = options.max_fragments;
  if (max_n >= 0 && n > max_n) {
    std::vector<Fragment> kept;
    kept.reserve(static_cast<size_t>(max_n));
    for (int64_t i = 0; i < max_n; ++i) {
      kept.push_back(fragments[static_cast<size_t>(i * n / max_n)]);
    }
    fragments.swap(kept);
  }
  return fragments;
}

int DirectionalDistanceTransform::WrappedChannel(float theta) const {
  const int q_count = std::max(q_count_, 1);
  const double t = WrapOrientation(theta);
  const int q = static_cast<int>(std::floor(t / kPi * q_count));
  return std::min(std::max(q, 0), q_count - 1);
}

DirectionalDistanceTransform::DirectionalDistanceTransform(const std::vector<Fragment>& fragments,
                                                           int width, int height,
                                                           const DistanceTransformOptions& options,
                                                           Storage* storage)
    : width_(width),
      height_(height),
      options_(options),
      q_count_(options.orientations),
      tau_(static_cast<float>(options.truncation)) {
  if (width < 0 || height < 0) {
    throw std::invalid_argument("DirectionalDistanceTransform: negative image size");
  }
  if (options.orientations < 1) {
    throw std::invalid_argument("DirectionalDistanceTransform: orientations must be >= 1");
  }
  if (!(options.truncation > 0.0) || !(options.lambda_step >= 0.0)) {
    throw std::invalid_argument(
        "DirectionalDistanceTransform: need truncation > 0 and lambda_step >= 0");
  }
  const int q_count = options.orientations;
  const float tau = tau_;
  const float step = static_cast<float>(options.lambda_step);

  // Bucket the fragments' (rounded) pixels by channel; pixels outside the image are ignored.
  std::vector<std::vector<cv::Point>> points(static_cast<size_t>(q_count));
  for (const Fragment& f : fragments) {
    const double rx = RoundPixel(f.x), ry = RoundPixel(f.y);
    if (!(rx >= 0 && ry >= 0 && rx < width && ry < height)) continue;
    points[static_cast<size_t>(Channel(f.theta))].emplace_back(static_cast<int>(rx),
                                                               static_cast<int>(ry));
  }

  // Per-channel truncated Euclidean DT, DT_q(x) = min(tau, min_f |x - f|). Two exact ways:
  //  * cv::distanceTransform(DIST_L2, DIST_MASK_PRECISE) on the fragments' bounding box grown
  //    by tau + 1: only there can DT_q be below tau, and the box holds every zero of the
  //    channel, so its DT equals the full-image one there; the rest stays tau.
  //  * "Stamping": min over the fragments of a precomputed disc of radius tau. Cost ~ n * pi
  //    tau^2 instead of ~ box area * (cost of a DT pixel), far cheaper for the sparse channels
  //    of ~1000 fragments spread over Q = 60 channels.
  // The disc holds float(sqrt(double(dx^2 + dy^2))), the correctly rounded Euclidean distance,
  // which is what DIST_MASK_PRECISE returns as well (checked bit for bit on 656x490 images);
  // the choice per channel is still the same as it always was, so that not even a difference
  // there could change a value.
  const int radius = static_cast<int>(std::ceil(options.truncation));
  const int margin = radius + 1;
  const int side = 2 * radius + 1;
  const double tau2 = options.truncation * options.truncation;
  // disc[(dy + r) * side + dx + r] = |(dx, dy)|; half_width[dy + r] = largest |dx| with
  // |(dx, dy)| < tau (pixels at >= tau are truncated to tau anyway).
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
  // Relative cost of one distanceTransform pixel vs one stamped pixel (measured ~20x on x86;
  // conservative, since a wrong choice is only slower, never different).
  constexpr int64_t kDtPixelCost = 8;

  // Per image row, the columns where some channel can be below tau: [lo, hi].
  std::vector<int> lo(static_cast<size_t>(height), width), hi(static_cast<size_t>(height), -1);
  // Stamped fragments by row, with their channel; densely covered channels get their DT here.
  struct Stamp {
    int x, q;
  };
  std::vector<std::vector<Stamp>> stamps(static_cast<size_t>(height));
  struct DenseChannel {
    int q;
    cv::Rect roi;
    cv::Mat dt;  // min(tau, distanceTransform) on roi
  };
  std::vector<DenseChannel> dense;
  for (int q = 0; q < q_count; ++q) {
    const auto& pts = points[static_cast<size_t>(q)];
    if (pts.empty()) continue;  // an empty channel is tau everywhere
    int x0 = width, y0 = height, x1 = -1, y1 = -1;
    for (const cv::Point& p : pts) {
      x0 = std::min(x0, p.x), y0 = std::min(y0, p.y);
      x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
    }
    const cv::Rect roi(
        cv::Point(std::max(x0 - margin, 0), std::max(y0 - margin, 0)),
        cv::Point(std::min(x1 + margin + 1, width), std::min(y1 + margin + 1, height)));
    if (static_cast<int64_t>(pts.size()) * disc_area <= kDtPixelCost * roi.area()) {
      for (const cv::Point& p : pts) {
        stamps[static_cast<size_t>(p.y)].push_back({p.x, q});
        for (int dy = std::max(-radius, -p.y); dy <= std::min(radius, height - 1 - p.y); ++dy) {
          const int hw = half_width[dy + radius];
          if (hw < 0) continue;
          lo[p.y + dy] = std::min(lo[p.y + dy], std::max(p.x - hw, 0));
          hi[p.y + dy] = std::max(hi[p.y + dy], std::min(p.x + hw, width - 1));
        }
      }
    } else {
      DenseChannel d{q, roi, cv::Mat()};
      cv::Mat binary(roi.size(), CV_8U, cv::Scalar(255));  // DT measures distance to zeros
      for (const cv::Point& p : pts) binary.at<uint8_t>(p.y - roi.y, p.x - roi.x) = 0;
      cv::Mat dt;
      cv::distanceTransform(binary, dt, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
      cv::min(dt, tau, d.dt);
      // The span covers whatever the DT put below tau, whether or not it is exactly Euclidean.
      for (int y = 0; y < roi.height; ++y) {
        const float* r = d.dt.ptr<float>(y);
        int a = 0, b = roi.width - 1;
        while (a <= b && !(r[a] < tau)) ++a;
        while (b >= a && !(r[b] < tau)) --b;
        if (a > b) continue;
        lo[roi.y + y] = std::min(lo[roi.y + y], roi.x + a);
        hi[roi.y + y] = std::max(hi[roi.y + y], roi.x + b);
      }
      dense.push_back(std::move(d));
    }
  }

  // Stored rows [row0_, row1_): the first to the last row with a non-empty span.
  row0_ = 0;
  while (row0_ < height && hi[row0_] < lo[row0_]) ++row0_;
  row1_ = height;
  while (row1_ > row0_ && hi[row1_ - 1] < lo[row1_ - 1]) --row1_;
  spans_.resize(static_cast<size_t>(row1_ - row0_));
  size_t total = 0;
  for (int y = row0_; y < row1_; ++y) {
    Span& s = spans_[static_cast<size_t>(y - row0_)];
    if (hi[y] >= lo[y]) s.x0 = lo[y], s.x1 = hi[y] + 1;
    s.offset = total;
    total += static_cast<size_t>(q_count) * static_cast<size_t>(s.x1 - s.x0);
  }
  if (total == 0) return;
  // The storage's buffer when it is free and large enough (use_count 1: no transform holds it,
  // and none can start to but through this storage), else a new one, with some room for the
  // next frames. Not value-initialised: every float is written below.
  if (storage && storage->buffer_ && storage->buffer_.use_count() == 1 &&
      storage->capacity_ >= total) {
    // The last other owner released it (an acq_rel decrement) before: see its reads finished.
    std::atomic_thread_fence(std::memory_order_acquire);
    data_ = storage->buffer_;
  } else {
    const size_t capacity = storage ? total + total / 4 : total;
    data_ = std::shared_ptr<float[]>(new float[capacity]);
    if (storage) storage->buffer_ = data_, storage->capacity_ = capacity;
  }

  // Row by row: the Q channel rows of an image row are built (tau, the dense channels' DT, the
  // stamped discs) and relaxed while they are in cache. Rows are independent, so running them
  // in parallel is bit-identical to a serial loop.
  cv::parallel_for_(cv::Range(row0_, row1_), [&](const cv::Range& range) {
    for (int y = range.start; y < range.end; ++y) {
      const Span& s = spans_[static_cast<size_t>(y - row0_)];
      const int w = s.x1 - s.x0;
      if (w == 0) continue;
      float* block = data_.get() + s.offset;
      std::fill(block, block + static_cast<size_t>(q_count) * w, tau);
      for (const DenseChannel& d : dense) {
        if (y < d.roi.y || y >= d.roi.y + d.roi.height) continue;
        // The span holds every column of this row where d.dt < tau.
        const int a = std::max(d.roi.x, s.x0), b = std::min(d.roi.x + d.roi.width, s.x1);
        if (a < b) {
          MinRow(block + static_cast<size_t>(d.q) * w + (a - s.x0),
                 d.dt.ptr<float>(y - d.roi.y) + (a - d.roi.x), b - a);
        }
      }
      for (int fy = std::max(y - radius, 0); fy <= std::min(y + radius, height - 1); ++fy) {
        const int dy = y - fy;
        const int hw = half_width[dy + radius];
        if (hw < 0) continue;
        for (const Stamp& p : stamps[static_cast<size_t>(fy)]) {
          // Inside the span by construction of lo/hi.
          const int xa = std::max(p.x - hw, 0), xb = std::min(p.x + hw, width - 1);
          MinRow(block + static_cast<size_t>(p.q) * w + (xa - s.x0),
                 &disc[static_cast<size_t>((dy + radius) * side + (xa - p.x) + radius)],
                 xb - xa + 1);
        }
      }
      RelaxChannels(block, q_count, w, step);
    }
  });
}

CameraFeatureExtractors::Camera& CameraFeatureExtractors::camera(int c) {
  if (c < 0) throw std::invalid_argument("CameraFeatureExtractors: negative camera index");
  std::lock_guard<std::mutex> lock(mutex_);
  if (cameras_.size() <= static_cast<size_t>(c)) cameras_.resize(static_cast<size_t>(c) + 1);
  if (!cameras_[c]) cameras_[c] = std::make_unique<Camera>();
  return *cameras_[c];
}

// Takes an idle workspace (or a new one) and gives it back when the call is over.
class CameraFeatureExtractors::Borrowed {
 public:
  explicit Borrowed(CameraFeatureExtractors* owner) : owner_(owner) {
    std::lock_guard<std::mutex> lock(owner_->mutex_);
    if (owner_->idle_.empty()) {
      work_ = std::make_unique<FeatureWorkspace>();
    } else {
      work_ = std::move(owner_->idle_.back());
      owner_->idle_.pop_back();
    }
  }
  ~Borrowed() {
    std::lock_guard<std::mutex> lock(owner_->mutex_);
    owner_->idle_.push_back(std::move(work_));
  }
  Borrowed(const Borrowed&) = delete;
  Borrowed& operator=(const Borrowed&) = delete;
  FeatureWorkspace* get() const { return work_.get(); }

 private:
  CameraFeatureExtractors* owner_;
  std::unique_ptr<FeatureWorkspace> work_;
};

cv::Mat CameraFeatureExtractors::Foreground(int camera_index, const cv::Mat& image_bgr,
                                            const cv::Mat& background_bgr,
                                            const ForegroundOptions& options,
                                            const cv::Mat& ignore) {
  Camera& c = camera(camera_index);
  const Borrowed work(this);
  return c.foreground.Extract(image_bgr, background_bgr, options, work.get(), ignore);
}

std::vector<Fragment> CameraFeatureExtractors::EdgeFragments(const cv::Mat& image_bgr,
                                                             const cv::Mat& foreground,
                                                             const EdgeOptions& options) {
  const Borrowed work(this);
  return ExtractEdgeFragments(image_bgr, foreground, options, work.get());
}

DirectionalDistanceTransform CameraFeatureExtractors::DistanceTransform(
    int camera_index, const std::vector<Fragment>& fragments, int width, int height,
    const DistanceTransformOptions& options) {
  return DirectionalDistanceTransform(fragments, width, height, options, &camera(camera_index).dt);
}

}  // namespace mocap
