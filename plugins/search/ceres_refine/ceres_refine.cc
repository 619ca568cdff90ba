// Search plugin "ceres_refine": local refinement of an estimate by Ceres' line-search minimizer
// on the likelihood's overall cost psi (Eq. 3), as the local optimisation stage that Gall et al.
// run after their global search. Meant as a second stage after an annealing search:
//   "search": [{"type": "hd_isa", ...}, {"type": "ceres_refine"}]
// The cost is not smooth at the pixel scale (distance-transform lookups, contour sampling), so
// the gradient comes from central differences with steps of a few mm / hundredths of a radian,
// all 2D+1 poses of one gradient scored in one batch (in parallel, like every evaluation).
#include <ceres/ceres.h>

#include "mocap/plugin.h"
#include "mocap/search.h"

namespace mocap {
namespace {

struct RefineOptions {
  int iterations = 10;   // line-search iterations (each costs about 2D+1 evaluations + line search)
  double step_mm = 4.0;  // central-difference step for translations
  double step_rad = 0.02;  // and for angles
};

RefineOptions ReadOptions(const ConfigNode& node) {
  ConfigReader r(node);
  RefineOptions o;
  o.iterations = r.Int("iterations", o.iterations, 1, 1000);
  o.step_mm = r.Double("step_mm", o.step_mm, 1e-3, 100);
  o.step_rad = r.Double("step_rad", o.step_rad, 1e-5, 1);
  r.Finish();
  return o;
}

// psi(x) and its finite-difference gradient for Ceres. Coordinates are scaled so that one unit
// is one difference step: the problem is better conditioned across mm and radians.
class PsiFunction final : public ceres::FirstOrderFunction {
 public:
  PsiFunction(SearchContext* ctx, const State& origin, Eigen::VectorXd scale, std::int64_t budget)
      : ctx_(ctx), origin_(origin), scale_(std::move(scale)), budget_(budget) {}

  int NumParameters() const override { return static_cast<int>(origin_.size()); }

  bool Evaluate(const double* u, double* cost, double* gradient) const override {
    const int d = NumParameters();
    const State x = ToState(u);
    std::vector<State> poses{x};
    if (gradient != nullptr) {
      for (int i = 0; i < d; ++i) {
        for (double s : {1.0, -1.0}) {
          State p = x;
          p[i] += s * scale_[i];
          poses.push_back(p);
        }
      }
    }
    // Beyond the budget the evaluation fails, and Ceres stops with its last accepted point.
    if (used_ + static_cast<std::int64_t>(poses.size()) > budget_) return false;
    used_ += static_cast<std::int64_t>(poses.size());
    CostBatch out;
    ctx_->Evaluate(poses, &out);
    *cost = out.total[0];
    if (gradient != nullptr) {
      for (int i = 0; i < d; ++i) gradient[i] = 0.5 * (out.total[1 + 2 * i] - out.total[2 + 2 * i]);
    }
    return true;
  }

  State ToState(const double* u) const {
    State x = origin_;
    for (int i = 0; i < x.size(); ++i) x[i] += u[i] * scale_[i];
    ctx_->model().ReflectIntoLimits(&x);
    return x;
  }

 private:
  SearchContext* ctx_;
  State origin_;
  Eigen::VectorXd scale_;
  std::int64_t budget_;
  mutable std::int64_t used_ = 0;
};

class CeresRefine final : public SearchStage {
 public:
  explicit CeresRefine(const ConfigNode& node) : o_(ReadOptions(node)) {}

  void Configure(const BodyModel& model, const LikelihoodCapabilities&) override {
    dofs_ = model.StateSize();
  }

  // The budget, an upper bound: three gradient batches (2D+1 poses each) per iteration (the
  // Wolfe line search evaluates gradients at its trial steps), plus the final comparison of
  // start and result. PsiFunction refuses evaluations beyond it, which ends the solve.
  std::int64_t SamplesPerFrame() const override { return Budget() + 2; }
  std::int64_t Budget() const {
    return static_cast<std::int64_t>(o_.iterations) * 3 * (2 * dofs_ + 1);
  }

  State Run(const State& start, SearchContext& ctx) override {
    const int d = static_cast<int>(start.size());
    Eigen::VectorXd scale(d);
    for (int i = 0; i < d; ++i) {
      scale[i] = ctx.model().dof_kinds()[i] == DofKind::kTranslation ? o_.step_mm : o_.step_rad;
    }
    auto* fn = new PsiFunction(&ctx, start, scale, Budget());
    ceres::GradientProblem problem(fn);  // takes ownership
    ceres::GradientProblemSolver::Options options;
    options.max_num_iterations = o_.iterations;
    options.line_search_direction_type = ceres::LBFGS;
    options.minimizer_progress_to_stdout = false;
    options.logging_type = ceres::SILENT;
    std::vector<double> u(d, 0.0);
    ceres::GradientProblemSolver::Summary summary;
    ceres::Solve(options, problem, u.data(), &summary);
    const State refined = fn->ToState(u.data());
    // Keep the start when refinement did not help (a noisy cost can fool the line search).
    CostBatch check;
    ctx.Evaluate({start, refined}, &check);
    ctx.RecordLayer(check.total[1]);
    return check.total[1] <= check.total[0] ? refined : start;
  }

 private:
  RefineOptions o_;
  int dofs_ = 0;  // the model's state size (Configure)
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN(
    "search", SearchStage, mocap::CeresRefine, "ceres_refine",
    "Local refinement of the estimate with Ceres (L-BFGS line search, finite differences)",
    "iterations (10): line-search iterations\n"
    "step_mm (4), step_rad (0.02): central-difference steps")
