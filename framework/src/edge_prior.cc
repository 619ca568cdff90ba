#include "mocap/edge_prior.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core/hal/intrin.hpp>
#include <vector>

#include "mocap/observation.h"

namespace mocap {

EdgePrior EdgePriorFromDistances(const Eigen::MatrixXd& distances, double temperature) {
  const int no = static_cast<int>(distances.rows());
  const int L = static_cast<int>(distances.cols());
  EdgePrior prior;
  prior.label_prob.resize(no, L);
  prior.label_mass.setZero(L);
  for (int i = 0; i < no; ++i) {
    double dmin = std::numeric_limits<double>::infinity();
    for (int l = 0; l < L; ++l) dmin = std::min(dmin, distances(i, l));
    // Eq. (9): softmax of -D/T, shifted by the row minimum so that small T does not underflow
    // to 0/0 (the shift cancels in the normalisation).
    double z = 0;
    for (int l = 0; l < L; ++l) {
      prior.label_prob(i, l) = std::exp(-(distances(i, l) - dmin) / temperature);
      z += prior.label_prob(i, l);
    }
    prior.label_prob.row(i) /= z;
  }
  // The numerator of Eq. (5).
  if (no > 0) prior.label_mass = prior.label_prob.colwise().sum().transpose();
  // Eq. (4); column i of the L x |O| matrix is contiguous, which is what a per-pose pass over
  // the observations adds up. A link without mass keeps zero weights.
  prior.weights.setZero(L, no);
  for (int l = 0; l < L; ++l) {
    if (prior.label_mass[l] > 0) {
      prior.weights.row(l) = prior.label_prob.col(l).transpose() / prior.label_mass[l];
    }
  }
  return prior;
}

namespace {

constexpr double kPi = 3.14159265358979323846;

// The fragments as arrays, for the loops below.
struct FragmentArrays {
  std::vector<float> x, y;
  std::vector<double> theta;
  bool theta_in_range = true;  // every theta in [0, pi)
  explicit FragmentArrays(const std::vector<Fragment>& fragments) {
    x.reserve(fragments.size()), y.reserve(fragments.size()), theta.reserve(fragments.size());
    for (const Fragment& f : fragments) {
      x.push_back(f.x), y.push_back(f.y), theta.push_back(f.theta);
      theta_in_range &= f.theta >= 0.0 && f.theta < kPi;
    }
  }
};

// out[k] = FragmentDistance(a_k, b, lambda) for k in [0, n), a given as arrays, when every theta
// is in [0, pi): there |theta_a - theta_b| < pi, so OrientationDistance's fmod by pi is the
// identity and is left out. The rest is the same IEEE operations in the same order (float
// differences of the coordinates, then double products, sum, sqrt, min and product; no FMA on
// this target), two at a time, so every double equals FragmentDistance's.
// `Op` combines: out[k] = op(dp, out[k]).
template <typename Op>
void DistancesInRange(const float* ax, const float* ay, const double* at, int n, const Fragment& b,
                      double lambda, double* out, Op op) {
  const double bt = b.theta;
  int k = 0;
#if CV_SIMD128_64F
  const cv::v_float32x4 vbx = cv::v_setall_f32(b.x), vby = cv::v_setall_f32(b.y);
  const cv::v_float64x2 vbt = cv::v_setall_f64(bt), vpi = cv::v_setall_f64(kPi);
  const cv::v_float64x2 vlambda = cv::v_setall_f64(lambda);
  for (; k + 4 <= n; k += 4) {
    const cv::v_float32x4 fx = cv::v_load(ax + k) - vbx, fy = cv::v_load(ay + k) - vby;
    const cv::v_float64x2 dx[2] = {cv::v_cvt_f64(fx), cv::v_cvt_f64_high(fx)};
    const cv::v_float64x2 dy[2] = {cv::v_cvt_f64(fy), cv::v_cvt_f64_high(fy)};
    for (int h = 0; h < 2; ++h) {
      const cv::v_float64x2 dist = cv::v_sqrt(dx[h] * dx[h] + dy[h] * dy[h]);
      const cv::v_float64x2 dt = cv::v_abs(cv::v_load(at + k + 2 * h) - vbt);
      // std::min(d, pi - d) is (pi - d < d) ? pi - d : d; v_min(a, b) is (a < b) ? a : b.
      const cv::v_float64x2 od = cv::v_min(vpi - dt, dt);
      cv::v_store(out + k + 2 * h, op(dist + vlambda * od, cv::v_load(out + k + 2 * h)));
    }
  }
#endif
  for (; k < n; ++k) {
    const double dx = ax[k] - b.x, dy = ay[k] - b.y;
    const double dt = std::fabs(at[k] - bt);
    out[k] = op(std::sqrt(dx * dx + dy * dy) + lambda * std::min(dt, kPi - dt), out[k]);
  }
}

// d(i, l) = std::min(d(i, l), dp) keeps the old value unless dp < it (so NaN never enters).
struct MinOp {
  double operator()(double dp, double old) const { return std::min(old, dp); }
#if CV_SIMD128_64F
  cv::v_float64x2 operator()(const cv::v_float64x2& dp, const cv::v_float64x2& old) const {
    return cv::v_min(dp, old);  // (dp < old) ? dp : old
  }
#endif
};
struct StoreOp {
  double operator()(double dp, double) const { return dp; }
#if CV_SIMD128_64F
  cv::v_float64x2 operator()(const cv::v_float64x2& dp, const cv::v_float64x2&) const { return dp; }
#endif
};

}  // namespace

EdgePrior ComputeEdgePrior(const std::vector<Fragment>& observed,
                           const std::vector<Fragment>& model, int num_links, double lambda,
                           double temperature) {
  const int no = static_cast<int>(observed.size());
  const int nm = static_cast<int>(model.size());
  const int L = num_links;
  // D_l(o_i) = min over link l's model fragments of d_P(o_i, p) (Eq. 9).
  Eigen::MatrixXd d = Eigen::MatrixXd::Constant(no, L, std::numeric_limits<double>::infinity());
  std::vector<bool> present(L, false);
  for (const Fragment& p : model) present[p.link] = true;
  const bool occluded = std::find(present.begin(), present.end(), false) != present.end();
  const FragmentArrays obs(observed);
  bool in_range = obs.theta_in_range;
  for (const Fragment& p : model) in_range &= p.theta >= 0.0 && p.theta < kPi;

  // Model fragment by model fragment over all observations (column p.link of d is contiguous):
  // each d(i, l) sees the same minima in the same order as a loop over i, then p.
  for (const Fragment& p : model) {
    double* col = d.data() + static_cast<Eigen::Index>(p.link) * no;
    if (in_range) {
      DistancesInRange(obs.x.data(), obs.y.data(), obs.theta.data(), no, p, lambda, col, MinOp());
    } else {
      for (int i = 0; i < no; ++i)
        col[i] = std::min(col[i], FragmentDistance(observed[i], p, lambda));
    }
  }
  // An occluded link (no model fragment) gets D_occ, the mean distance between O^c and Pi^c,
  // summed in the original order (over i, then p) so that it is the same double. Only then:
  // it is all |O| |Pi| distances once more.
  double d_occ = 0.0;
  if (occluded && no > 0 && nm > 0) {
    const FragmentArrays mod(model);
    std::vector<double> row(static_cast<size_t>(nm));
    double all_pairs = 0;
    for (int i = 0; i < no; ++i) {
      if (in_range) {
        // d_P is symmetric in its two fragments: the same operations on negated float
        // differences (exact), squared, and on |theta_p - theta_o| = |theta_o - theta_p|.
        DistancesInRange(mod.x.data(), mod.y.data(), mod.theta.data(), nm, observed[i], lambda,
                         row.data(), StoreOp());
      } else {
        for (int k = 0; k < nm; ++k) row[k] = FragmentDistance(observed[i], model[k], lambda);
      }
      for (int k = 0; k < nm; ++k) all_pairs += row[k];
    }
    d_occ = all_pairs / (double(no) * model.size());
  }
  for (int l = 0; l < L; ++l) {
    if (!present[l]) d.col(l).setConstant(d_occ);
  }
  return EdgePriorFromDistances(d, temperature);
}

Eigen::MatrixXd CameraWeights(const std::vector<EdgePrior>& per_camera, bool uniform) {
  const int nc = static_cast<int>(per_camera.size());
  const int L = nc > 0 ? static_cast<int>(per_camera[0].label_mass.size()) : 0;
  Eigen::MatrixXd w = Eigen::MatrixXd::Constant(L, nc, nc > 0 ? 1.0 / nc : 0.0);
  if (uniform) return w;
  for (int l = 0; l < L; ++l) {
    double total = 0;
    for (int c = 0; c < nc; ++c) total += per_camera[c].label_mass[l];
    if (total <= 0) continue;  // no camera has evidence: keep the uniform average
    for (int c = 0; c < nc; ++c) w(l, c) = per_camera[c].label_mass[l] / total;
  }
  return w;
}

}  // namespace mocap
