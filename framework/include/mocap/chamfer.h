// The observation->model half of oriented chamfer matching (paper Eq. 3, docs/method.md §3):
// for every observed fragment o the truncated distance to the nearest model fragment,
//   d(o, Pi) = min(tau, min_{pi in Pi} d_P(o, pi)),  d_P = |o - pi| + lambda * dtheta(o, pi).
// The model set changes with every pose, so it is indexed per pose (Build) and queried for the
// ~1000 observed fragments of the camera. The other half, model->observation, is one lookup per
// model fragment in the frame's DirectionalDistanceTransform (observation.h).
#pragma once

#include <vector>

#include "mocap/types.h"

namespace mocap {

class ModelFragmentIndex {
 public:
  // Indexes `model` (image px) for queries truncated at `tau` (px). Keeps its buffers between
  // calls: rebuilding for the next pose allocates nothing once the sizes have been seen.
  void Build(const std::vector<Fragment>& model, float tau);

  // min(tau, min over the indexed fragments of d_P(o, pi)) with d_P evaluated in float as
  //   sqrt(dx*dx + dy*dy) + lambda * min(|dtheta|, pi - |dtheta|),
  // which is bit for bit what a brute-force loop over all fragments returns (the search only
  // skips fragments that provably cannot be nearer). `tau` when nothing is indexed.
  float Nearest(const Fragment& o, float lambda) const;

  // out[i] = Nearest(observed[i], lambda) for every i.
  void NearestAll(const std::vector<Fragment>& observed, float lambda, float* out) const;

  float tau() const { return tau_; }
  int size() const { return start_.empty() ? 0 : start_.back(); }

 private:
  float ScanRange(const Fragment& o, float lambda, int k0, int k1, float best) const;

  float tau_ = 0.f;
  float cell_ = 1.f;           // px, side of a grid cell
  float x0_ = 0.f, y0_ = 0.f;  // the grid's origin (top-left of cell 0)
  int cols_ = 0, rows_ = 0;
  std::vector<int> start_;  // cols_*rows_+1 prefix offsets into the sorted arrays
  // The fragments ordered by cell, as separate arrays (one load per coordinate).
  std::vector<float> sorted_x_, sorted_y_, sorted_theta_;
  std::vector<int> cell_of_, fill_;
};

// Brute force over every model fragment: the reference ModelFragmentIndex must equal.
float NearestFragmentBruteForce(const Fragment& o, const std::vector<Fragment>& model, float lambda,
                                float tau);

}  // namespace mocap
