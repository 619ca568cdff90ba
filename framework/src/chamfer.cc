// ModelFragmentIndex: a uniform grid over the model fragments' bounding box, searched ring by
// ring around the query's cell with an exact early exit. Cost per query grows with the distance
// to the nearest fragment, not with the number of fragments nearby (the former 3x3 cells of tau
// px held hundreds of them on a body's contours).
#include "mocap/chamfer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core/hal/intrin.hpp>

namespace mocap {
namespace {

constexpr float kPiF = static_cast<float>(M_PI);

// Side of a grid cell, px. Model fragments lie every ~2 px along contours; the nearest one to an
// observed fragment on a tracked body is a few px away, inside the 3x3 block of cells around it
// for two thirds of the queries (measured on cone and mesh bodies: 4, 6 and 10 px were slower).
constexpr float kCellPx = 8.f;
constexpr int kPad =
    4;  // >= the SIMD group (an AVX2 path of 8 measured no faster: ranges are short)

// d_P in float, the expression the search and the brute force share (bit-identical minima).
inline float PairDistance(float ox, float oy, float otheta, float px, float py, float ptheta,
                          float lambda) {
  const float dx = ox - px, dy = oy - py;
  float dt = std::fabs(otheta - ptheta);
  dt = std::min(dt, kPiF - dt);
  return std::sqrt(dx * dx + dy * dy) + lambda * dt;
}

}  // namespace

void ModelFragmentIndex::Build(const std::vector<Fragment>& model, float tau) {
  tau_ = tau;
  cell_ = kCellPx;
  const int n = static_cast<int>(model.size());
  // kPad entries at +inf after the last fragment, read by the last group of a scan.
  sorted_x_.assign(n + kPad, std::numeric_limits<float>::infinity());
  sorted_y_.assign(n + kPad, std::numeric_limits<float>::infinity());
  sorted_theta_.assign(n + kPad, 0.f);
  if (n == 0) {
    cols_ = rows_ = 0;
    start_.assign(1, 0);
    return;
  }
  float xmin = model[0].x, xmax = model[0].x, ymin = model[0].y, ymax = model[0].y;
  for (const Fragment& f : model) {
    xmin = std::min(xmin, f.x), xmax = std::max(xmax, f.x);
    ymin = std::min(ymin, f.y), ymax = std::max(ymax, f.y);
  }
  x0_ = xmin, y0_ = ymin;
  const float inv = 1.f / cell_;
  cols_ = static_cast<int>((xmax - xmin) * inv) + 1;
  rows_ = static_cast<int>((ymax - ymin) * inv) + 1;
  start_.assign(static_cast<size_t>(cols_) * rows_ + 1, 0);
  cell_of_.resize(n);
  for (int k = 0; k < n; ++k) {
    const int cx = std::min(static_cast<int>((model[k].x - x0_) * inv), cols_ - 1);
    const int cy = std::min(static_cast<int>((model[k].y - y0_) * inv), rows_ - 1);
    cell_of_[k] = cy * cols_ + cx;
    ++start_[cell_of_[k] + 1];
  }
  for (int i = 0; i < cols_ * rows_; ++i) start_[i + 1] += start_[i];
  fill_.assign(start_.begin(), start_.end() - 1);
  for (int k = 0; k < n; ++k) {
    const int at = fill_[cell_of_[k]]++;
    sorted_x_[at] = model[k].x;
    sorted_y_[at] = model[k].y;
    sorted_theta_[at] = model[k].theta;
  }
}

// min(best, d_P(o, pi_k)) over k in [k0, k1). Four pairs at a time without branches: the same IEEE
// operations in every lane as PairDistance (sqrt, min and abs are exact), so the same bits.
float ModelFragmentIndex::ScanRange(const Fragment& o, float lambda, int k0, int k1,
                                    float best) const {
  const float* xs = sorted_x_.data();
  const float* ys = sorted_y_.data();
  const float* ts = sorted_theta_.data();
#if CV_SIMD128
  // Four pairs at a time, the last group running past k1 into the next cells or the padding
  // (at +inf: d = inf). Fragments beyond the range are real fragments, and the answer is the
  // minimum over all of them, so taking a few more into the minimum never changes it.
  const cv::v_float32x4 ox = cv::v_setall_f32(o.x), oy = cv::v_setall_f32(o.y);
  const cv::v_float32x4 ot = cv::v_setall_f32(o.theta), pi = cv::v_setall_f32(kPiF);
  const cv::v_float32x4 lam = cv::v_setall_f32(lambda);
  cv::v_float32x4 vbest = cv::v_setall_f32(best);
  for (int k = k0; k < k1; k += 4) {
    const cv::v_float32x4 dx = ox - cv::v_load(xs + k), dy = oy - cv::v_load(ys + k);
    cv::v_float32x4 dt = cv::v_abs(ot - cv::v_load(ts + k));
    dt = cv::v_min(dt, pi - dt);
    const cv::v_float32x4 d = cv::v_sqrt(dx * dx + dy * dy) + lam * dt;
    vbest = cv::v_min(d, vbest);  // minps returns its second operand for a NaN d, as std::min
  }
  return cv::v_reduce_min(vbest);
#else
  for (int k = k0; k < k1; ++k) {
    best = std::min(best, PairDistance(o.x, o.y, o.theta, xs[k], ys[k], ts[k], lambda));
  }
  return best;
#endif
}

float ModelFragmentIndex::Nearest(const Fragment& o, float lambda) const {
  // A non-finite query is at no finite distance (what the brute force's std::min gives too).
  if (cols_ == 0 || !std::isfinite(o.x) || !std::isfinite(o.y) || !std::isfinite(o.theta)) {
    return tau_;
  }
  const float inv = 1.f / cell_;
  const float fx = (o.x - x0_) * inv, fy = (o.y - y0_) * inv;
  // Farther than tau from the grid's box along one axis: every fragment is at >= tau.
  const float out_x = std::max({0.f, -fx, fx - cols_}) * cell_;
  const float out_y = std::max({0.f, -fy, fy - rows_}) * cell_;
  if (!(std::max(out_x, out_y) < tau_)) return tau_;
  const int cx = static_cast<int>(std::floor(fx)), cy = static_cast<int>(std::floor(fy));
  // Distance from o to its own cell's border: a fragment outside the block of cells at ring
  // distance <= R is at least R * cell + margin away. The slack absorbs the rounding of cell
  // assignment (fragments on a cell border may be filed in either neighbour).
  const float margin =
      cell_ * std::min({fx - cx, cx + 1 - fx, fy - cy, cy + 1 - fy}) - 1e-3f * cell_;
  float best = std::numeric_limits<float>::max();
  // The cells x in [xa, xb] of row y are consecutive in memory: one range.
  auto scan_row = [&](int y, int xa, int xb) {
    if (y < 0 || y >= rows_) return;
    xa = std::max(xa, 0), xb = std::min(xb, cols_ - 1);
    if (xa > xb) return;
    const int k0 = start_[y * cols_ + xa], k1 = start_[y * cols_ + xb + 1];
    if (k0 < k1) best = ScanRange(o, lambda, k0, k1, best);
  };
  // The 3x3 block first (rings 0 and 1: where the nearest fragment of a tracked contour is),
  // then ring after ring until nothing outside can be nearer.
  for (int y = cy - 1; y <= cy + 1; ++y) scan_row(y, cx - 1, cx + 1);
  for (int r = 1;; ++r) {
    const float bound = r * cell_ + margin;
    if (best <= bound || bound >= tau_) break;
    const int n = r + 1;
    scan_row(cy - n, cx - n, cx + n);
    scan_row(cy + n, cx - n, cx + n);
    for (int y = cy - n + 1; y <= cy + n - 1; ++y) {
      scan_row(y, cx - n, cx - n);
      scan_row(y, cx + n, cx + n);
    }
  }
  return std::min(best, tau_);
}

void ModelFragmentIndex::NearestAll(const std::vector<Fragment>& observed, float lambda,
                                    float* out) const {
  const int n = static_cast<int>(observed.size());
  for (int i = 0; i < n; ++i) out[i] = Nearest(observed[i], lambda);
}

float NearestFragmentBruteForce(const Fragment& o, const std::vector<Fragment>& model, float lambda,
                                float tau) {
  float best = std::numeric_limits<float>::max();
  for (const Fragment& p : model) {
    best = std::min(best, PairDistance(o.x, o.y, o.theta, p.x, p.y, p.theta, lambda));
  }
  return std::min(best, tau);
}

}  // namespace mocap
