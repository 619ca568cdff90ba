// Local refinement on image residuals (docs/method.md §5, "Refinement"): from a start pose (the
// global search's estimate), Levenberg-Marquardt with Ceres on
//   E(x) = 1/C sum_c [ 1/|Pi_c| sum_k rho(DT3_c(pi_k(x), q_k))                  model->observation
//                    + w_cov/|O_c| sum_i rho(|o_i - pi_m(i)(x)|) ]               observation->model
//        + w_prior sum_j ((x_j - x0_j) / unit_j)^2 + w_time sum_j ((x_j - xbar_j) / unit_j)^2,
// rho(d) = d^2 / (d^2 + sigma^2) (Geman-McClure, as the likelihood), so that E mirrors Eq. (3):
//   - pi_k(x) is the projection of the point (1 - t) v0(x) + t v1(x) of a contour edge of the
//     posed mesh; which edges are contours, which of their samples are visible, their
//     orientation channel q_k and the correspondences m(i) are fixed within one round and
//     recomputed between rounds (visibility is piecewise constant, so it has no derivative);
//   - DT3_c is the frame's directional distance transform, read through
//     ceres::BiCubicInterpolator so that the residual is smooth between pixels;
//   - the observation->model term keeps the model covering the observation: without it the
//     model could shrink onto a few strong edges and lower the first term;
//   - joint limits are the solver's bounds;
//   - the last term (optional, SetTemporalCentre) pulls towards the frame's prediction xbar: with
//     the constant-position prediction it penalises the velocity, a temporal smoothing that
//     trades lag for less jitter.
// Derivatives: d pi / d x by the chain rule, analytically through the interpolant and the
// robust function; the projection's 2x3 Jacobian and the vertices' 3xD Jacobian by central
// differences of functions that are smooth (Camera::Project, BodyModel::PoseMesh), which is
// accurate to ~1e-6 relative, unlike differences of the image cost itself (piecewise constant
// at the pixel scale).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/camera.h"
#include "mocap/observation.h"
#include "mocap/render.h"

namespace mocap {

struct ContourFitOptions {
  int rounds = 3;                // visibility and correspondences recomputed this many times
  int iterations = 10;           // Levenberg-Marquardt iterations per round
  double sigma_px = 10;          // rho's scale (ocm's sigma_px)
  double coverage_weight = 1.0;  // w_cov
  double prior_weight = 1e-4;    // w_prior, per unit_mm = 100 mm and unit_rad = 1 rad
  double temporal_weight = 0;    // w_time, the same units; 0: no temporal term
  double fd_step_mm = 1.0;       // central-difference steps of the vertex Jacobian
  double fd_step_rad = 2e-3;
  ContourOptions contour;  // model fragments: spacing, occlusion test
};

// One camera's observation: its calibration, the frame's transform and its fragments O^c.
struct ContourFitView {
  const Camera* camera = nullptr;
  const DirectionalDistanceTransform* distance_transform = nullptr;
  const std::vector<Fragment>* observed = nullptr;
};

struct ContourFitResult {
  State x;
  double initial_cost = 0, final_cost = 0;  // E at the start and at x
  std::int64_t residual_evaluations = 0;    // evaluations of every residual (Evaluate calls)
  std::int64_t jacobian_evaluations = 0;    // of those, with the Jacobian
};

class ContourFit {
 public:
  ContourFit(const BodyModel& model, std::vector<ContourFitView> views,
             const ContourFitOptions& options);

  // The temporal term's centre xbar (used when temporal_weight > 0), and optionally a factor
  // per coordinate on its weight (empty: 1 everywhere).
  void SetTemporalCentre(const State& centre, Eigen::VectorXd factors = {}) {
    temporal_centre_ = centre;
    temporal_root_.resize(centre.size());
    for (int j = 0; j < centre.size(); ++j) {  // as sqrt(w_time * factor_j), bit for bit
      temporal_root_[j] = std::sqrt(options_.temporal_weight *
                                    (factors.size() == centre.size() ? factors[j] : 1.0));
    }
  }
  // Rounds of (Linearize at x, solve) from `start` (clamped into the limits).
  ContourFitResult Run(const State& start);

  // Fixes, at pose x, what a round keeps constant: the visible contour samples, their channels,
  // the correspondences of the observed fragments. Sets the prior's centre to x the first time.
  void Linearize(const State& x);
  int NumResiduals() const { return num_residuals_; }
  // E's residuals at x under the current linearization (E = sum r^2), and their Jacobian
  // (NumResiduals() x D, row-major) when `jacobian` is non-null. False if x cannot be posed.
  bool Evaluate(const double* x, double* residuals, double* jacobian) const;

 private:
  struct Sample {  // one visible model fragment
    int camera = 0;
    ContourSample where;
    int local0 = 0, local1 = 0;  // rows of where.v0, where.v1 in used_vertices_
    float theta = 0;             // its channel's orientation, fixed
    double weight = 0;           // sqrt(1 / (C |Pi_c|))
  };
  struct Match {  // an observed fragment and the sample it corresponds to
    int sample = 0;
    double u = 0, v = 0;
    double weight = 0;  // sqrt(w_cov / (C |O_c|))
  };

  bool HasTemporalTerm() const {
    return options_.temporal_weight > 0 && temporal_centre_.size() == dofs_;
  }

  const BodyModel& model_;
  std::vector<ContourFitView> views_;
  ContourFitOptions options_;
  int dofs_ = 0;
  State prior_centre_;
  State temporal_centre_;
  Eigen::VectorXd temporal_root_;  // sqrt(w_time * factor_j) per coordinate
  bool has_prior_centre_ = false;
  Eigen::VectorXd unit_;
  std::vector<Sample> samples_;
  std::vector<Match> matches_;
  std::vector<int> used_vertices_;  // the vertices the samples sit on, sorted
  // The posed mesh and the two posings of each central difference: allocated once, reused by
  // every evaluation (Ceres calls Evaluate on one thread).
  mutable Mesh posed_, plus_, minus_;
  int num_residuals_ = 0;
};

}  // namespace mocap
