// From per-link conditional costs phi_l (Eq. 7) to the per-subspace marginal costs psi_i that
// weight each subspace's samples (Eqs. 1, 2, 8, 12).
#pragma once

#include "mocap/body_model.h"

namespace mocap {

struct MarginalOptions {
  // phi~_torso = phi_torso + the costs of the links attached to the torso (head, upper arms,
  // upper legs): the paper's fix for the weakly constrained torso (§4). With a chest (the
  // torso split at the spine) the torso adds the chest and the links on it too, and the chest
  // adds its own (head, upper arms).
  bool augment_torso = true;
  // With augment_torso: phi~_torso adds every link's cost, the whole limb chains (the torso moves
  // all of them, so that its samples are weighted by the full pose's fit, not only by its
  // children's), instead of the attached links only.
  bool torso_chains = false;
  // chain: psi_i = phi~_i + sum over ancestors a of phi_a, the negative log joint along the
  // root-to-i chain (Monte Carlo marginalisation, Eq. 2). conditional: psi_i = phi~_i.
  bool chain = true;
};

// `phi` is N x L (one row per sample); returns psi, N x L.
Eigen::MatrixXd MarginalCosts(const BodyModel& model, const Eigen::MatrixXd& phi,
                              const MarginalOptions& options);

}  // namespace mocap
