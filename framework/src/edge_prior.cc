#include "mocap/edge_prior.h"

#include <cmath>
#include <limits>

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

EdgePrior ComputeEdgePrior(const std::vector<Fragment>& observed,
                           const std::vector<Fragment>& model, int num_links, double lambda,
                           double temperature) {
  const int no = static_cast<int>(observed.size());
  const int L = num_links;
  // D_l(o_i) = min over link l's model fragments of d_P(o_i, p) (Eq. 9).
  Eigen::MatrixXd d = Eigen::MatrixXd::Constant(no, L, std::numeric_limits<double>::infinity());
  std::vector<bool> present(L, false);
  for (const Fragment& p : model) present[p.link] = true;
  double all_pairs = 0;
  for (int i = 0; i < no; ++i) {
    for (const Fragment& p : model) {
      const double dp = FragmentDistance(observed[i], p, lambda);
      all_pairs += dp;
      d(i, p.link) = std::min(d(i, p.link), dp);
    }
  }
  // An occluded link (no model fragment) gets D_occ, the mean distance between O^c and Pi^c.
  const double d_occ = (no > 0 && !model.empty()) ? all_pairs / (double(no) * model.size()) : 0.0;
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
