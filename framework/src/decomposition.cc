#include "mocap/decomposition.h"

namespace mocap {

Eigen::MatrixXd MarginalCosts(const BodyModel& model, const Eigen::MatrixXd& phi,
                              const MarginalOptions& options) {
  const auto& links = model.links();
  const int L = static_cast<int>(links.size());
  Eigen::MatrixXd tilde = phi;
  if (options.augment_torso) {
    // The torso, split at the spine or not, adds the links attached to it; with a chest
    // (skeleton.h) the chest also adds its own children (head, upper arms): it is as weakly
    // constrained by its own edges as the rigid torso.
    const int chest = model.LinkIndex("chest");
    for (int l = 1; l < L; ++l) {
      const int p = links[l].parent;
      if (p == 0 || (chest >= 0 && p == chest) || options.torso_chains) tilde.col(0) += phi.col(l);
      if (chest >= 0 && p == chest) tilde.col(chest) += phi.col(l);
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
