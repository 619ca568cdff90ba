// The edge prior of the decomposed likelihood (paper §3.4): which link each observed edge
// fragment belongs to, and which camera sees each link, from the prior pose X-bar.
#pragma once

#include <vector>

#include "mocap/types.h"

namespace mocap {

struct EdgePrior {
  // |O| x L: P(l | o_i, c), Eq. (9):
  //   P(l|o_i,c) ∝ exp(-D_l(o_i) / T),  D_l(o_i) = min_{p in Pi_l(X-bar)} d_P(o_i, p),
  //   or, for a link without synthesized fragments (occluded), the mean distance between O^c and
  //   Pi^c(X-bar): D_occ = sum_{o, p} d_P(o, p) / (|O| |Pi|).
  Eigen::MatrixXd label_prob;
  // L x |O|: W_{l,i} = P(x = o_i | l, c) = P(l|o_i,c) / sum_o P(l|o,c), Eq. (4).
  Eigen::MatrixXd weights;
  // L: sum_o P(l|o,c), the numerator of Eq. (5).
  Eigen::VectorXd label_mass;
};

// Eqs. (9), (4), (5) from the distances alone, for any kind of observation feature (edge
// fragments, foreground pixels, ...): `distances` is |O| x L, D_l(o_i) = the distance of
// observation i to link l's model features in X-bar; the caller puts its D_occ in the column of
// a link without model features (occluded). `temperature` is T.
EdgePrior EdgePriorFromDistances(const Eigen::MatrixXd& distances, double temperature);

// The edge prior of fragments: D_l(o_i) = min_{p in Pi_l} d_P(o_i, p) and D_occ as above, then
// EdgePriorFromDistances. `observed` is O^c, `model` is Pi^c(X-bar) with link labels in
// [0, num_links); `lambda` is d_P's orientation weight (px/rad); `temperature` is T.
EdgePrior ComputeEdgePrior(const std::vector<Fragment>& observed,
                           const std::vector<Fragment>& model, int num_links, double lambda,
                           double temperature);

// Eq. (5): P(c|l) = sum_o P(l|o,c) / sum_c' sum_o P(l|o,c'), as an L x C matrix (columns are
// cameras). `uniform` gives 1/C everywhere (the literature's plain average over cameras).
Eigen::MatrixXd CameraWeights(const std::vector<EdgePrior>& per_camera, bool uniform);

}  // namespace mocap
