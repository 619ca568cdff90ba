#include "contour_fit.h"

#include <ceres/ceres.h>
#include <ceres/cubic_interpolation.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;

// One orientation channel of a directional distance transform as the infinite grid that
// ceres::BiCubicInterpolator reads: value(row, col) = DT3 at pixel (col, row), tau outside.
struct ChannelGrid {
  enum { DATA_DIMENSION = 1 };
  const DirectionalDistanceTransform* dt;
  float theta;  // any orientation inside the channel
  void GetValue(int row, int col, double* f) const {
    *f = dt->Lookup(static_cast<float>(col), static_cast<float>(row), theta);
  }
};

// sqrt(rho(d)) = d / sqrt(d^2 + sigma^2) and its derivative: squared, the Geman-McClure term.
inline double RobustRoot(double d, double sigma, double* derivative) {
  const double q = d * d + sigma * sigma;
  const double root = std::sqrt(q);
  *derivative = sigma * sigma / (q * root);
  return d / root;
}

// pi(p) and its 2x3 Jacobian by central differences (Project is smooth in p away from the
// camera plane); false when p or a neighbour is not in front of the camera.
bool ProjectWithJacobian(const Camera& camera, const Eigen::Vector3d& p, Eigen::Vector2d* uv,
                         Eigen::Matrix<double, 2, 3>* jac) {
  if (!camera.Project(p, uv)) return false;
  if (jac == nullptr) return true;
  constexpr double h = 0.05;  // mm: ~1e-5 of a body-to-camera distance
  for (int a = 0; a < 3; ++a) {
    Eigen::Vector3d plus = p, minus = p;
    plus[a] += h;
    minus[a] -= h;
    Eigen::Vector2d up, um;
    if (!camera.Project(plus, &up) || !camera.Project(minus, &um)) return false;
    jac->col(a) = (up - um) / (2 * h);
  }
  return true;
}

// Ceres' view of E: one parameter block, the state.
class ContourCost final : public ceres::CostFunction {
 public:
  ContourCost(const ContourFit* fit, int dofs, std::int64_t* evaluations, std::int64_t* jacobians)
      : fit_(fit), evaluations_(evaluations), jacobians_(jacobians) {
    set_num_residuals(fit->NumResiduals());
    mutable_parameter_block_sizes()->push_back(dofs);
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    ++*evaluations_;
    double* jac = jacobians != nullptr ? jacobians[0] : nullptr;
    if (jac != nullptr) ++*jacobians_;
    return fit_->Evaluate(parameters[0], residuals, jac);
  }

 private:
  const ContourFit* fit_;
  std::int64_t* evaluations_;
  std::int64_t* jacobians_;
};

}  // namespace

ContourFit::ContourFit(const BodyModel& model, std::vector<ContourFitView> views,
                       const ContourFitOptions& options)
    : model_(model),
      views_(std::move(views)),
      options_(options),
      dofs_(model.StateSize()),
      posed_(model.RestMesh()),
      plus_(model.RestMesh()),
      minus_(model.RestMesh()) {
  for (const ContourFitView& v : views_) {
    if (v.camera == nullptr || v.distance_transform == nullptr || v.observed == nullptr ||
        v.distance_transform->width() == 0) {
      throw std::invalid_argument("ContourFit: every view needs a camera, a transform, fragments");
    }
  }
  unit_.resize(dofs_);
  for (int j = 0; j < dofs_; ++j) {
    unit_[j] = StateUnit(model.dof_kinds()[j]);
  }
}

void ContourFit::Linearize(const State& x) {
  if (!has_prior_centre_) {
    prior_centre_ = x;
    has_prior_centre_ = true;
  }
  Mesh& posed = posed_;
  model_.PoseMesh(x, &posed);
  std::vector<Eigen::Vector3f> normals;
  ComputeFaceNormals(posed, &normals);
  ContourScratch scratch;
  std::vector<Fragment> fragments;
  std::vector<ContourSample> where;
  samples_.clear();
  matches_.clear();
  const double cams = static_cast<double>(views_.size());
  for (size_t c = 0; c < views_.size(); ++c) {
    const ContourFitView& view = views_[c];
    const DirectionalDistanceTransform& dt = *view.distance_transform;
    SynthesizeContourFragments(posed, *view.camera, options_.contour, &scratch, &fragments,
                               &normals, &where);
    if (fragments.empty()) continue;
    const int first = static_cast<int>(samples_.size());
    const int q_count = dt.options().orientations;
    const double weight = std::sqrt(1.0 / (cams * fragments.size()));
    for (size_t k = 0; k < fragments.size(); ++k) {
      const int q = dt.Channel(fragments[k].theta);
      Sample s;
      s.camera = static_cast<int>(c);
      s.where = where[k];
      s.theta = static_cast<float>((q + 0.5) * kPi / q_count);
      s.weight = weight;
      samples_.push_back(s);
    }
    // Correspondences: each observed fragment's nearest model fragment under d_P (Eq. 3's
    // distance), kept when nearer than tau; the others add a constant to E.
    const std::vector<Fragment>& observed = *view.observed;
    if (observed.empty()) continue;
    const double lambda = dt.options().lambda_step * q_count / kPi;
    const double tau = dt.options().truncation;
    const double match_weight = std::sqrt(options_.coverage_weight / (cams * observed.size()));
    for (const Fragment& o : observed) {
      double best = tau;
      int best_k = -1;
      for (size_t k = 0; k < fragments.size(); ++k) {
        const double dx = o.x - fragments[k].x, dy = o.y - fragments[k].y;
        const double dtheta = std::fabs(o.theta - fragments[k].theta);
        const double d = std::sqrt(dx * dx + dy * dy) + lambda * std::min(dtheta, kPi - dtheta);
        if (d < best) {
          best = d;
          best_k = static_cast<int>(k);
        }
      }
      if (best_k < 0) continue;
      Match m;
      m.sample = first + best_k;
      m.u = o.x;
      m.v = o.y;
      m.weight = match_weight;
      matches_.push_back(m);
    }
  }
  used_vertices_.clear();
  for (const Sample& s : samples_) {
    used_vertices_.push_back(s.where.v0);
    used_vertices_.push_back(s.where.v1);
  }
  std::sort(used_vertices_.begin(), used_vertices_.end());
  used_vertices_.erase(std::unique(used_vertices_.begin(), used_vertices_.end()),
                       used_vertices_.end());
  // Each sample's two vertices as rows of the vertex Jacobians that Evaluate computes.
  auto local = [&](int vertex) {
    return static_cast<int>(std::lower_bound(used_vertices_.begin(), used_vertices_.end(), vertex) -
                            used_vertices_.begin());
  };
  for (Sample& s : samples_) {
    s.local0 = local(s.where.v0);
    s.local1 = local(s.where.v1);
  }
  num_residuals_ = static_cast<int>(samples_.size() + 2 * matches_.size()) + dofs_;
  if (HasTemporalTerm()) num_residuals_ += dofs_;
}

bool ContourFit::Evaluate(const double* x, double* residuals, double* jacobian) const {
  const int d = dofs_;
  const State state = Eigen::Map<const Eigen::VectorXd>(x, d);
  Mesh& posed = posed_;
  model_.PoseMesh(state, &posed);
  const size_t nv = used_vertices_.size();
  // The used vertices' 3 x D Jacobians, by central differences of the posed mesh.
  std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>> vjac;
  if (jacobian != nullptr) {
    vjac.assign(nv, Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, d));
    Mesh& plus = plus_;
    Mesh& minus = minus_;
    for (int j = 0; j < d; ++j) {
      const double h = model_.dof_kinds()[j] == DofKind::kTranslation ? options_.fd_step_mm
                                                                      : options_.fd_step_rad;
      State xp = state, xm = state;
      xp[j] += h;
      xm[j] -= h;
      model_.PoseMesh(xp, &plus);
      model_.PoseMesh(xm, &minus);
      for (size_t i = 0; i < nv; ++i) {
        const int v = used_vertices_[i];
        vjac[i].col(j) =
            (plus.vertices[v].cast<double>() - minus.vertices[v].cast<double>()) / (2 * h);
      }
    }
  }

  const double sigma = options_.sigma_px;
  std::vector<Eigen::Vector2d> uv(samples_.size());
  std::vector<Eigen::Matrix<double, 2, Eigen::Dynamic>> uv_jac(jacobian ? samples_.size() : 0);
  std::vector<char> projected(samples_.size(), 0);
  int row = 0;
  for (size_t k = 0; k < samples_.size(); ++k, ++row) {
    const Sample& s = samples_[k];
    const ContourFitView& view = views_[s.camera];
    const double t = s.where.t;
    const Eigen::Vector3d p = (1 - t) * posed.vertices[s.where.v0].cast<double>() +
                              t * posed.vertices[s.where.v1].cast<double>();
    Eigen::Matrix<double, 2, 3> dproj;
    double* jrow = jacobian != nullptr ? jacobian + static_cast<size_t>(row) * d : nullptr;
    if (jrow != nullptr) std::fill(jrow, jrow + d, 0.0);
    if (!ProjectWithJacobian(*view.camera, p, &uv[k], jacobian ? &dproj : nullptr)) {
      double unused;
      residuals[row] =
          s.weight * RobustRoot(view.distance_transform->options().truncation, sigma, &unused);
      continue;
    }
    projected[k] = 1;
    // The interpolator keeps a reference to its grid: the grid must outlive it.
    const ChannelGrid grid{view.distance_transform, s.theta};
    const ceres::BiCubicInterpolator<ChannelGrid> dt(grid);
    double f = 0, dfdr = 0, dfdc = 0;
    dt.Evaluate(uv[k].y(), uv[k].x(), &f, &dfdr, &dfdc);
    double drho = 0;
    residuals[row] = s.weight * RobustRoot(f, sigma, &drho);
    if (jrow == nullptr) continue;
    const Eigen::Matrix<double, 3, Eigen::Dynamic> dp =
        (1 - t) * vjac[s.local0] + t * vjac[s.local1];
    uv_jac[k] = dproj * dp;
    const Eigen::RowVector2d grad(dfdc, dfdr);
    Eigen::Map<Eigen::RowVectorXd>(jrow, d) = s.weight * drho * (grad * uv_jac[k]);
  }
  for (const Match& m : matches_) {
    double* j0 = jacobian != nullptr ? jacobian + static_cast<size_t>(row) * d : nullptr;
    if (j0 != nullptr) std::fill(j0, j0 + 2 * d, 0.0);
    if (!projected[m.sample]) {  // the sample is behind the camera: no pull
      residuals[row] = residuals[row + 1] = 0;
      row += 2;
      continue;
    }
    // r = w e / sqrt(|e|^2 + sigma^2), e = o - uv: |r|^2 = w^2 rho(|e|), smooth at e = 0.
    const Eigen::Vector2d e = Eigen::Vector2d(m.u, m.v) - uv[m.sample];
    const double s = 1.0 / std::sqrt(e.squaredNorm() + sigma * sigma);
    residuals[row] = m.weight * s * e.x();
    residuals[row + 1] = m.weight * s * e.y();
    if (j0 != nullptr) {
      const Eigen::Matrix2d dr_de =
          m.weight * (s * Eigen::Matrix2d::Identity() - s * s * s * e * e.transpose());
      const Eigen::Matrix<double, 2, Eigen::Dynamic> jm = -dr_de * uv_jac[m.sample];
      Eigen::Map<Eigen::RowVectorXd>(j0, d) = jm.row(0);
      Eigen::Map<Eigen::RowVectorXd>(j0 + d, d) = jm.row(1);
    }
    row += 2;
  }
  const double root_w = std::sqrt(options_.prior_weight);
  for (int j = 0; j < d; ++j, ++row) {
    residuals[row] = root_w * (x[j] - prior_centre_[j]) / unit_[j];
    if (jacobian != nullptr) {
      double* jr = jacobian + static_cast<size_t>(row) * d;
      std::fill(jr, jr + d, 0.0);
      jr[j] = root_w / unit_[j];
    }
  }
  if (HasTemporalTerm()) {
    for (int j = 0; j < d; ++j, ++row) {
      const double root_t = temporal_root_[j];
      residuals[row] = root_t * (x[j] - temporal_centre_[j]) / unit_[j];
      if (jacobian != nullptr) {
        double* jr = jacobian + static_cast<size_t>(row) * d;
        std::fill(jr, jr + d, 0.0);
        jr[j] = root_t / unit_[j];
      }
    }
  }
  return true;
}

ContourFitResult ContourFit::Run(const State& start) {
  ContourFitResult result;
  State x = start;
  for (int j = 0; j < dofs_; ++j) {
    if (model_.FullTurn(j)) {
      // No bound on the heading, and the temporal centre on the start's side of +-pi: a body
      // turning through pi is neither stopped there nor pulled a full turn back.
      if (temporal_centre_.size() == dofs_) {
        temporal_centre_[j] = x[j] + model_.Difference(j, temporal_centre_[j], x[j]);
      }
      if (has_prior_centre_) prior_centre_[j] = x[j] + model_.Difference(j, prior_centre_[j], x[j]);
      continue;
    }
    x[j] = std::clamp(x[j], model_.lower_limits()[j], model_.upper_limits()[j]);
  }
  auto cost_at = [&](const State& s) {
    std::vector<double> r(num_residuals_);
    Evaluate(s.data(), r.data(), nullptr);
    ++result.residual_evaluations;
    double e = 0;
    for (double v : r) e += v * v;
    return e;
  };
  for (int round = 0; round < options_.rounds; ++round) {
    Linearize(x);
    if (samples_.empty()) break;
    if (round == 0) result.initial_cost = cost_at(x);
    ceres::Problem::Options problem_options;
    ceres::Problem problem(problem_options);
    std::vector<double> u(x.data(), x.data() + dofs_);
    problem.AddResidualBlock(
        new ContourCost(this, dofs_, &result.residual_evaluations, &result.jacobian_evaluations),
        nullptr, u.data());
    for (int j = 0; j < dofs_; ++j) {
      if (model_.lower_limits()[j] < model_.upper_limits()[j] && !model_.FullTurn(j)) {
        problem.SetParameterLowerBound(u.data(), j, model_.lower_limits()[j]);
        problem.SetParameterUpperBound(u.data(), j, model_.upper_limits()[j]);
      }
    }
    ceres::Solver::Options solver;
    solver.minimizer_type = ceres::TRUST_REGION;
    solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    solver.linear_solver_type = ceres::DENSE_QR;
    solver.max_num_iterations = options_.iterations;
    solver.num_threads = 1;
    solver.logging_type = ceres::SILENT;
    solver.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    x = Eigen::Map<const Eigen::VectorXd>(u.data(), dofs_);
  }
  // E at the result under the last round's linearization.
  result.final_cost = samples_.empty() ? result.initial_cost : cost_at(x);
  result.x = x;
  return result;
}

}  // namespace mocap
