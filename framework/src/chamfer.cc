// ModelFragmentIndex: a uniform grid over the model fragments' bounding box, searched ring by
// ring around the query's cell with an exact early exit. Cost per query grows with the distance
// to the nearest fragment, not with the number of fragments nearby (the former 3x3 cells of tau
// px held hundreds of them on a body's contours).
#include "mocap/chamfer.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mocap {
namespace {

constexpr float kPiF = static_cast<float>(M_PI);

// Side of a grid cell, px. Model fragments lie every ~2 px along contours; the nearest one to an
// observed fragment on a tracked body is a few px away, found within the first one or two rings.
constexpr float kCellPx = 8.f;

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
  sorted_x_.resize(n);
  sorted_y_.resize(n);
  sorted_theta_.resize(n);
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

float ModelFragmentIndex::Nearest(const Fragment& o, float lambda) const {
  if (cols_ == 0) return tau_;
  const float inv = 1.f / cell_;
  const float fx = (o.x - x0_) * inv, fy = (o.y - y0_) * inv;
  // Farther than tau from the grid's box along one axis: every fragment is at >= tau.
  const float out_x = std::max({0.f, -fx, fx - cols_}) * cell_;
  const float out_y = std::max({0.f, -fy, fy - rows_}) * cell_;
  if (!(std::max(out_x, out_y) < tau_)) return tau_;  // also NaN coordinates
  const int cx = static_cast<int>(std::floor(fx)), cy = static_cast<int>(std::floor(fy));
  // Distance from o to its own cell's border: a fragment outside the block of cells at ring
  // distance <= R is at least R * cell + margin away. The slack absorbs the rounding of cell
  // assignment (fragments on a cell border may be filed in either neighbour).
  const float margin =
      cell_ * std::min({fx - cx, cx + 1 - fx, fy - cy, cy + 1 - fy}) - 1e-3f * cell_;
  float best = std::numeric_limits<float>::max();
  float best2 = best;  // fl(best * best): a fragment with dx^2 + dy^2 >= best2 cannot be nearer
  const float* xs = sorted_x_.data();
  const float* ys = sorted_y_.data();
  const float* ts = sorted_theta_.data();
  auto scan_cell = [&](int x, int y) {
    const int c = y * cols_ + x;
    for (int k = start_[c], end = start_[c + 1]; k < end; ++k) {
      const float dx = o.x - xs[k], dy = o.y - ys[k];
      if (dx * dx + dy * dy >= best2) continue;  // sqrt(e2) >= best, so d_P >= best
      const float d = PairDistance(o.x, o.y, o.theta, xs[k], ys[k], ts[k], lambda);
      if (d < best) {
        best = d;
        best2 = best * best;
      }
    }
  };
  for (int r = 0;; ++r) {
    const int ya = std::max(cy - r, 0), yb = std::min(cy + r, rows_ - 1);
    const int xa = std::max(cx - r, 0), xb = std::min(cx + r, cols_ - 1);
    if (ya <= yb && xa <= xb) {
      for (int y = ya; y <= yb; ++y) {
        if (y == cy - r || y == cy + r) {
          for (int x = xa; x <= xb; ++x) scan_cell(x, y);  // top and bottom rows of the ring
        } else {
          if (cx - r >= 0 && cx - r < cols_) scan_cell(cx - r, y);  // its left and right cells
          if (r > 0 && cx + r >= 0 && cx + r < cols_) scan_cell(cx + r, y);
        }
      }
    }
    const float bound = r * cell_ + margin;
    if (best <= bound || bound >= tau_) break;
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
