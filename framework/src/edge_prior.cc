#include "mocap/edge_prior.h"

#include <cmath>
#include <limits>

#include "mocap/observation.h"

namespace mocap {

EdgePrior ComputeEdgePrior(const std::vector<Fragment>& observed,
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
      const double dp = FragmentDistance(observed[i], p, lambda);
      all_pairs += dp;
      d(i, p.link) = std::min(d(i, p.link), dp);
    }
  }
  const double d_occ = (no > 0 && !model.empty()) ? all_pairs / (double(no) * model.size()) : 0.0;
  EdgePrior prior;
  prior.label_prob.resize(no, L);
  prior.label_mass.setZero(L);
  for (int i = 0; i < no; ++i) {
    double dmin = std::numeric_limits<double>::infinity();
    for (int l = 0; l < L; ++l) {
      if (!present[l]) d(i, l) = d_occ;
      dmin = std::min(dmin, d(i, l));
    }
    // Softmax of -D/T, shifted by the minimum so that small T does not underflow to 0/0.
    double z = 0;
    for (int l = 0; l < L; ++l) {
      prior.label_prob(i, l) = std::exp(-(d(i, l) - dmin) / temperature);
      z += prior.label_prob(i, l);
    }
    prior.label_prob.row(i) /= z;
  }
  if (no > 0) prior.label_mass = prior.label_prob.colwise().sum().transpose();
  prior.weights.setZero(L, no);
  for (int l = 0; l < L; ++l) {
    if (prior.label_mass[l] > 0) prior.weights.row(l) = prior.label_prob.col(l).transpose() / prior.label_mass[l];
  }
  return prior;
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
