#include "mocap/decomposition.h"

namespace mocap {

Eigen::MatrixXd MarginalCosts(const BodyModel& model, const Eigen::MatrixXd& phi,
                              const MarginalOptions& options) {
  const auto& links = model.links();
  const int L = static_cast<int>(links.size());
  Eigen::MatrixXd tilde = phi;
  if (options.augment_torso) {
    for (int l = 0; l < L; ++l) {
      if (links[l].parent == 0 || (options.torso_chains && l > 0)) tilde.col(0) += phi.col(l);
    }
  }
  if (!options.chain) return tilde;
  Eigen::MatrixXd psi = tilde;
  for (int l = 0; l < L; ++l) {
    // Ancestors add their raw phi (whether phi~ belongs there is unstated; docs/method.md §4).
    for (int a = links[l].parent; a >= 0; a = links[a].parent) psi.col(l) += phi.col(a);
  }
  return psi;
}

}  // namespace mocap
