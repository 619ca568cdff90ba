// Search plugin "ceres_refine": local refinement of an estimate with Ceres, as the local
// optimisation stage that Gall et al. run after their global search. Meant as a stage after an
// annealing search:
//   "search": [{"type": "hd_isa", ...}, {"type": "ceres_refine"}]
// Two methods:
//   "contours" (contour_fit.h): Levenberg-Marquardt on image residuals, the model's contour
//     points against the frame's directional distance transforms (bicubic interpolation) plus
//     the observed fragments against their model correspondences, with analytic derivatives
//     through the interpolant and the chain rule to the state. Needs a likelihood that exposes
//     its distance transforms (ObservationView::distance_transform, e.g. ocm).
//   "psi": L-BFGS on the likelihood's overall cost psi (Eq. 3) with central-difference
//     gradients. psi is piecewise constant at the pixel scale, so the steps are a few mm /
//     hundredths of a radian; kept as the baseline the contour method is measured against.
// "auto" (the default) takes "contours" when every camera's observation has a transform.
// Either way the result is kept only when psi says it is no worse than the start.
#include <ceres/ceres.h>

#include <algorithm>
#include <stdexcept>
#include <string>

#include "contour_fit.h"
#include "mocap/plugin.h"
#include "mocap/search.h"

namespace mocap {
namespace {

struct RefineOptions {
  std::string method = "auto";  // "auto", "contours", "psi"
  // psi: line-search iterations (each costs about 2D+1 evaluations + line search);
  // contours: Levenberg-Marquardt iterations per round.
  int iterations = 10;
  double step_mm = 4.0;    // psi: central-difference step for translations
  double step_rad = 0.02;  // and for angles
  ContourFitOptions contour;
  // The temporal term fades where the body moves: coordinate d's weight is multiplied by
  // 1 / (1 + (m_d / (fade * unit_d))^2), m_d its recent motion per frame
  // (SearchContext::recent_motion), unit_d 100 mm or 1 rad. 0: the same weight everywhere.
  double temporal_fade = 0;
  // contours only: further starts, {link: [offset, ...]}: the estimate with that link's block
  // moved by each offset (rad, or mm for translations). Each is refined like the estimate, and
  // the likelihood keeps the cheapest of start and results. For a body that the search turned
  // the wrong way (a chest twisted against the hips the other way round).
  Json restarts = Json::object();
  std::string restarts_pointer;
  // contours only: further starts from the previous stage's proposals (SearchContext::proposals,
  // e.g. an annealing search's cheapest distinct samples), the first this many; the likelihood
  // keeps the cheapest result. For a limb that the search's weighted mean put between two
  // places.
  int proposals = 0;
  std::string proposals_pointer;
};

RefineOptions ReadOptions(const ConfigNode& node) {
  ConfigReader r(node);
  RefineOptions o;
  o.method = r.Choice("method", o.method, {"auto", "contours", "psi"});
  o.iterations = r.Int("iterations", o.iterations, 1, 1000);
  o.step_mm = r.Double("step_mm", o.step_mm, 1e-3, 100);
  o.step_rad = r.Double("step_rad", o.step_rad, 1e-5, 1);
  ContourFitOptions& c = o.contour;
  c.iterations = o.iterations;
  c.rounds = r.Int("rounds", c.rounds, 1, 100);
  c.sigma_px = r.Double("sigma_px", c.sigma_px, 0.1, 1000);
  c.coverage_weight = r.Double("coverage_weight", c.coverage_weight, 0, 1e6);
  c.prior_weight = r.Double("prior_weight", c.prior_weight, 0, 1e6);
  c.temporal_weight = r.Double("temporal_weight", c.temporal_weight, 0, 1e6);
  o.temporal_fade = r.Double("temporal_fade", o.temporal_fade, 0, 100);
  if (o.temporal_fade > 0 && c.temporal_weight == 0) {
    throw ConfigError(node.ChildPointer("temporal_fade"),
                      "applies to the temporal term only (set temporal_weight > 0)");
  }
  c.contour.spacing_px = r.Double("model_spacing_px", c.contour.spacing_px, 0.25, 50);
  o.proposals = r.Int("proposals", o.proposals, 0, 100);
  o.proposals_pointer = node.ChildPointer("proposals");
  const ConfigNode restarts = r.Child("restarts");
  o.restarts_pointer = restarts.pointer();
  if (!restarts.json().is_null()) {
    if (!restarts.json().is_object()) restarts.Fail("must be an object {link: [offset, ...]}");
    o.restarts = restarts.json();
  }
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

  void Configure(const BodyModel& model, const LikelihoodCapabilities& caps) override {
    dofs_ = model.StateSize();
    if (o_.method == "contours" && !caps.distance_transforms) {
      throw std::runtime_error(
          "method \"contours\" needs a likelihood that exposes its distance transforms (e.g. "
          "ocm); set method: psi");
    }
    contours_ = o_.method == "contours" || (o_.method == "auto" && caps.distance_transforms);
    if (o_.proposals > 0 && !contours_) {
      throw ConfigError(o_.proposals_pointer, "proposals need the contour method");
    }
    // The restarts' offsets, as state offsets: checked against the model's links here.
    restart_offsets_.clear();
    for (auto it = o_.restarts.begin(); it != o_.restarts.end(); ++it) {
      const std::string where = o_.restarts_pointer + "/" + it.key();
      const int link = model.LinkIndex(it.key());
      if (link < 0) throw ConfigError(where, "the model has no link " + it.key());
      if (!contours_) throw ConfigError(where, "restarts need the contour method");
      const LinkInfo& info = model.links()[link];
      if (!it.value().is_array()) throw ConfigError(where, "must be a list of offsets");
      for (size_t k = 0; k < it.value().size(); ++k) {
        const Json& v = it.value()[k];
        if (!v.is_array() || static_cast<int>(v.size()) != info.dof_count ||
            !std::all_of(v.begin(), v.end(), [](const Json& e) { return e.is_number(); })) {
          throw ConfigError(
              where + "/" + std::to_string(k),
              "must be " + std::to_string(info.dof_count) + " numbers (the link's block)");
        }
        State offset = State::Zero(model.StateSize());
        for (int i = 0; i < info.dof_count; ++i) offset[info.dof_offset + i] = v[i].get<double>();
        restart_offsets_.push_back(offset);
      }
    }
  }

  // The budget, an upper bound: three gradient batches (2D+1 poses each) per iteration (the
  // Wolfe line search evaluates gradients at its trial steps), plus the final comparison of
  // start and result. PsiFunction refuses evaluations beyond it, which ends the solve.
  // With "contours", only the final comparison: its own work is counted as residual
  // evaluations (SearchContext::CountResidualEvaluations).
  std::int64_t SamplesPerFrame() const override {
    const auto restarts = static_cast<std::int64_t>(restart_offsets_.size()) + o_.proposals;
    return contours_ ? 2 + restarts : Budget() + 2;
  }
  std::int64_t Budget() const {
    return static_cast<std::int64_t>(o_.iterations) * 3 * (2 * dofs_ + 1);
  }

  State Run(const State& start, SearchContext& ctx) override {
    std::vector<ObservationView> observations;
    if (contours_) {
      for (int c = 0; c < static_cast<int>(ctx.cameras().size()); ++c) {
        observations.push_back(ctx.likelihood().Observation(c));
      }
    }
    const bool have_transforms =
        !observations.empty() &&
        std::all_of(observations.begin(), observations.end(),
                    [](const ObservationView& v) { return v.distance_transform.width() > 0; });
    if (contours_ && !have_transforms) {
      throw std::runtime_error(
          "ceres_refine: method \"contours\" needs the sequence's cameras and the likelihood's "
          "distance transforms, and the frame has none");
    }
    std::vector<State> candidates = {start};  // the start, then the refinements
    if (have_transforms) {
      std::vector<ContourFitView> views;
      for (size_t c = 0; c < observations.size(); ++c) {
        views.push_back(
            {&ctx.cameras()[c], &observations[c].distance_transform, &observations[c].fragments});
      }
      ContourFit fit(ctx.model(), std::move(views), o_.contour);
      const bool temporal = ctx.prediction().size() == start.size();
      const Eigen::VectorXd factors = temporal ? TemporalFactors(ctx) : Eigen::VectorXd();
      if (temporal) fit.SetTemporalCentre(ctx.prediction(), factors);
      for (size_t k = 0; k <= restart_offsets_.size(); ++k) {
        State from = start;
        if (k > 0) {
          from += restart_offsets_[k - 1];
          ctx.model().ReflectIntoLimits(&from);
        }
        const ContourFitResult r = fit.Run(from);
        ctx.CountResidualEvaluations(r.residual_evaluations);
        candidates.push_back(r.x);
        WrapFullTurns(ctx.model(), &candidates.back());
      }
      const size_t proposed = std::min<size_t>(o_.proposals, ctx.proposals().size());
      for (size_t k = 0; k < proposed; ++k) {
        const State& proposal = ctx.proposals()[k];
        if (temporal) {
          // A proposal is the hypothesis that what it changed moved there: those coordinates
          // are not pulled back to the prediction, the others are as for the estimate.
          Eigen::VectorXd f = factors.size() == start.size()
                                  ? factors
                                  : Eigen::VectorXd(Eigen::VectorXd::Ones(start.size()));
          for (int d = 0; d < f.size(); ++d) {
            if (proposal[d] != start[d]) f[d] = 0.0;
          }
          fit.SetTemporalCentre(ctx.prediction(), f);
        }
        const ContourFitResult r = fit.Run(proposal);
        ctx.CountResidualEvaluations(r.residual_evaluations);
        candidates.push_back(r.x);
        WrapFullTurns(ctx.model(), &candidates.back());
      }
    } else {
      candidates.push_back(RunPsi(start, ctx));
    }
    // The cheapest by psi (what the search is judged by); the start when refinement did not
    // help. Ties: the refined estimate over the start, the estimate's refinement over a
    // restart's.
    CostBatch check;
    ctx.Evaluate(candidates, &check);
    size_t refined = 1;  // the cheapest refinement, recorded as the stage's layer
    for (size_t k = 2; k < candidates.size(); ++k) {
      if (check.total[k] < check.total[refined]) refined = k;
    }
    ctx.RecordLayer(check.total[refined]);
    return check.total[refined] <= check.total[0] ? candidates[refined] : start;
  }

 private:
  // The temporal term's factor per coordinate (empty without temporal_fade): a limb that moves
  // is not pulled back to where it was, a still one is.
  Eigen::VectorXd TemporalFactors(const SearchContext& ctx) const {
    const Eigen::VectorXd& m = ctx.recent_motion();
    if (o_.temporal_fade <= 0 || m.size() != ctx.model().StateSize()) return {};
    Eigen::VectorXd f(m.size());
    for (int d = 0; d < m.size(); ++d) {
      const double r = m[d] / (o_.temporal_fade * StateUnit(ctx.model().dof_kinds()[d]));
      f[d] = 1.0 / (1.0 + r * r);
    }
    return f;
  }

  // The refinement leaves full turns unbounded: a heading past +-pi is put back into its range
  // (only then, so that every other result is the solver's to the bit).
  static void WrapFullTurns(const BodyModel& model, State* x) {
    for (int d = 0; d < x->size(); ++d) {
      if (model.FullTurn(d) &&
          ((*x)[d] < model.lower_limits()[d] || (*x)[d] > model.upper_limits()[d])) {
        model.ReflectIntoLimits(x);
        return;
      }
    }
  }

  State RunPsi(const State& start, SearchContext& ctx) const {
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
    return fn->ToState(u.data());
  }

  RefineOptions o_;
  std::vector<State> restart_offsets_;  // state offsets of the further starts (Configure)
  int dofs_ = 0;                        // the model's state size (Configure)
  bool contours_ = false;  // the contour method (Configure: from method and the likelihood)
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN(
    "search", SearchStage, mocap::CeresRefine, "ceres_refine",
    "Local refinement of the estimate with Ceres: image residuals (Levenberg-Marquardt, "
    "bicubic distance transforms) or psi (L-BFGS, finite differences)",
    "method (auto): contours, psi, or auto = contours when the likelihood exposes its transforms\n"
    "iterations (10): Levenberg-Marquardt iterations per round with contours, line-search\n"
    "  iterations with psi\n"
    "rounds (3): contours: visibility and correspondences recomputed between rounds\n"
    "sigma_px (10): contours: Geman-McClure scale of both residuals\n"
    "coverage_weight (1): contours: weight of the observation->model term\n"
    "prior_weight (1e-4): contours: pull to the start per 100 mm / 1 rad\n"
    "temporal_weight (0): contours: pull to the frame's prediction, the same units\n"
    "temporal_fade (0): contours: the pull fades on coordinates whose recent motion per "
    "frame passes this many units\n"
    "model_spacing_px (2): contours: model fragment spacing\n"
    "restarts ({}): contours: {link: [offset, ...]}, further starts with that link's block "
    "moved; psi keeps the cheapest\n"
    "proposals (0): contours: also refine the previous stage's first N proposals, an annealing "
    "search's cheapest distinct last-layer samples\n"
    "step_mm (4), step_rad (0.02): psi: central-difference steps")
