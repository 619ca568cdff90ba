// Search plugins "isa", "apf", "hd_isa", "hd_apf": annealing searches over one frame, built from
// this one source with two switches (see CMakeLists.txt):
//   MOCAP_ANNEALING_ISA         1: interacting simulated annealing (Gall et al. IJCV 2010)
//                               0: annealed particle filter (Deutscher & Reid IJCV 2005)
//   MOCAP_ANNEALING_DECOMPOSED  1: the paper's decomposed search HD (Eqs. 11-12): each link's
//                               subspace is weighted by its own marginal cost psi_i, resampled
//                               by its own weights and recombined (crossover by part).
// The options are the same for all four, so an experiment switches method by one word.
#include <algorithm>
#include <cmath>

#include "mocap/decomposition.h"
#include "mocap/particles.h"
#include "mocap/plugin.h"
#include "mocap/search.h"

#ifndef MOCAP_ANNEALING_ISA
#error "define MOCAP_ANNEALING_ISA"
#endif
#ifndef MOCAP_ANNEALING_DECOMPOSED
#error "define MOCAP_ANNEALING_DECOMPOSED"
#endif

namespace mocap {
namespace {

constexpr bool kIsa = MOCAP_ANNEALING_ISA;
constexpr bool kDecomposed = MOCAP_ANNEALING_DECOMPOSED;

struct AnnealingOptions {
  int layers = 10;
  int particles = 100;
  // Survival-rate target of each layer's weights, ESS/N (bodytrack's AnnealingFactor; the
  // "annealing schedule parameter" alpha = 0.2 of the paper for ISA, 0.5 for APF).
  double alpha = kIsa ? 0.2 : 0.5;
  // Adaptive diffusion: Sigma = gamma/(N-1) sum (x - mean)(x - mean)^T + delta I (Gall; gamma=0.4).
  double gamma = 0.4;
  double delta_mm2 = 1.0, delta_rad2 = 1e-4;
  // Covariance of the diffusion: "full", "block" (per link), "diagonal". HD always uses block
  // (independent block resampling removes cross-block correlation, docs/method.md §5c).
  std::string covariance = kDecomposed ? "block" : "diagonal";
  // Spread of the first layer around the prediction (docs/method.md §5: 30 mm, 0.05 / 0.15 rad).
  double init_translation_mm = 30, init_global_rad = 0.05, init_joint_rad = 0.15;
  // Per link, a first-layer spread of its own (rad) instead of init_joint_rad: {name: rad}.
  std::vector<std::pair<std::string, double>> init_link_rad;
  std::string init_link_rad_pointer;
  // A spread that follows the motion: each coordinate's first-layer deviation is at least
  // motion_spread times its recent displacement per frame (SearchContext::recent_motion), so a
  // fast limb is searched wider than a still one. 0: the fixed spread alone.
  double motion_spread = 0.0;
  // APF only: probability that a particle is rebuilt by crossover, every coordinate from an
  // independently resampled parent (Deutscher & Reid).
  double crossover = 0.0;
  // HD only: beta per subspace (ESS/N = alpha per block) or one beta from the overall cost.
  bool per_subspace_beta = true;
  // HD only: every this many layers the observation is relabelled from the current estimate
  // (the edge prior of Eq. 9 and P(c|l) from it instead of the prediction; 0: never, as in the
  // paper). A limb that moved far since the last frame otherwise keeps being scored against
  // the edges near where it was predicted.
  int relabel_every = 0;
  // Links whose children keep their world orientation when the link's block is sampled,
  // recombined or diffused (OrientationKeeper, docs/method.md §5): e.g. ["chest"], so that a
  // chest twist moves the shoulders without swinging the arms. Empty: the paper's blocks.
  std::vector<std::string> keep_orientation;
  std::string keep_orientation_pointer;
  MarginalOptions marginal;
};

AnnealingOptions ReadOptions(const ConfigNode& node) {
  ConfigReader r(node);
  AnnealingOptions o;
  o.layers = r.Int("layers", o.layers, 1, 1000);
  o.particles = r.Int("particles", o.particles, 2, 100000);
  o.alpha = r.Double("alpha", o.alpha, 1e-3, 0.999);
  o.gamma = r.Double("gamma", o.gamma, 0, 10);
  o.delta_mm2 = r.Double("delta_mm2", o.delta_mm2, 0, 1e6);
  o.delta_rad2 = r.Double("delta_rad2", o.delta_rad2, 0, 10);
  o.covariance = r.Choice("covariance", o.covariance, {"full", "block", "diagonal"});
  o.init_translation_mm = r.Double("init_translation_mm", o.init_translation_mm, 0, 1e4);
  o.init_global_rad = r.Double("init_global_rad", o.init_global_rad, 0, 10);
  o.init_joint_rad = r.Double("init_joint_rad", o.init_joint_rad, 0, 10);
  o.motion_spread = r.Double("motion_spread", o.motion_spread, 0, 100);
  const ConfigNode per_link = r.Child("init_link_rad");
  o.init_link_rad_pointer = per_link.pointer();
  if (!per_link.json().is_null()) {
    if (!per_link.json().is_object()) per_link.Fail("must be an object {link: rad}");
    for (auto it = per_link.json().begin(); it != per_link.json().end(); ++it) {
      if (!it.value().is_number() || it.value().get<double>() < 0) {
        throw ConfigError(per_link.pointer() + "/" + it.key(), "must be a number >= 0 (rad)");
      }
      o.init_link_rad.emplace_back(it.key(), it.value().get<double>());
    }
  }
  const ConfigNode keep = r.Child("keep_orientation");
  o.keep_orientation_pointer = keep.pointer();
  if (!keep.json().is_null()) {
    if (!keep.json().is_array()) keep.Fail("must be a list of link names");
    for (size_t i = 0; i < keep.json().size(); ++i) {
      if (!keep.json()[i].is_string()) {
        throw ConfigError(keep.pointer() + "/" + std::to_string(i), "must be a link name");
      }
      o.keep_orientation.push_back(keep.json()[i].get<std::string>());
    }
  }
  // Options of one variant only are refused by the others: a silent no-op ruins an experiment.
  auto refuse = [&](const char* key, const char* applies_to) {
    if (r.Has(key)) {
      throw ConfigError(node.ChildPointer(key), std::string("applies to ") + applies_to +
                                                    " only, not to " MOCAP_SEARCH_NAME);
    }
  };
  if (!kIsa && !kDecomposed) {
    o.crossover = r.Double("crossover", o.crossover, 0, 1);
  } else {
    refuse("crossover", "apf");
  }
  if (kDecomposed) {
    o.per_subspace_beta =
        r.Choice("beta", "per_subspace", {"per_subspace", "shared"}) == "per_subspace";
    o.marginal.augment_torso = r.Bool("augment_torso", o.marginal.augment_torso);
    o.marginal.torso_chains = r.Bool("torso_chains", o.marginal.torso_chains);
    if (o.marginal.torso_chains && !o.marginal.augment_torso) {
      throw ConfigError(r.node().ChildPointer("torso_chains"),
                        "needs augment_torso (the chains are what the torso is augmented with)");
    }
    o.marginal.chain = r.Choice("marginal", "chain", {"chain", "conditional"}) == "chain";
    o.relabel_every = r.Int("relabel_every", o.relabel_every, 0, 1000);
  } else {
    for (const char* key : {"beta", "augment_torso", "torso_chains", "marginal", "relabel_every"})
      refuse(key, "hd_isa and hd_apf");
  }
  r.Finish();
  return o;
}

class AnnealingSearch final : public SearchStage {
 public:
  explicit AnnealingSearch(const ConfigNode& node) : o_(ReadOptions(node)) {}

  void Configure(const BodyModel& model, const LikelihoodCapabilities& caps) override {
    if (kDecomposed && !caps.per_link_costs) {
      throw std::runtime_error(
          "the decomposed search needs per-link costs; the likelihood gives "
          "none (set its option decompose: true)");
    }
    std::vector<int> parents;
    for (size_t i = 0; i < o_.keep_orientation.size(); ++i) {
      const int link = model.LinkIndex(o_.keep_orientation[i]);
      if (link < 0) {
        std::string names;
        for (const LinkInfo& l : model.links()) names += (names.empty() ? "" : ", ") + l.name;
        throw ConfigError(
            o_.keep_orientation_pointer + "/" + std::to_string(i),
            "the model has no link \"" + o_.keep_orientation[i] + "\" (its links: " + names + ")");
      }
      parents.push_back(link);
    }
    keeper_ = OrientationKeeper(model, parents);
    joint_rad_.assign(model.StateSize(), o_.init_joint_rad);
    for (const auto& [name, rad] : o_.init_link_rad) {
      const int link = model.LinkIndex(name);
      if (link <= 0) {
        throw ConfigError(o_.init_link_rad_pointer + "/" + name,
                          link == 0 ? "the root's spread is init_global_rad"
                                    : "the model has no link \"" + name + "\"");
      }
      const LinkInfo& info = model.links()[link];
      for (int d = 0; d < info.dof_count; ++d) joint_rad_[info.dof_offset + d] = rad;
    }
  }

  std::int64_t SamplesPerFrame() const override {
    return static_cast<std::int64_t>(o_.layers) * o_.particles;
  }

  State Run(const State& start, SearchContext& ctx) override {
    const BodyModel& model = ctx.model();
    const int n = o_.particles;
    std::mt19937_64& rng = ctx.rng();
    std::vector<State> x(n, start);
    InitialSpread(model, ctx, &x, rng);

    CostBatch costs;
    Eigen::MatrixXd w;  // N x B: weights per block (B = 1 for the plain searches)
    for (int m = 0; m < o_.layers; ++m) {
      ctx.Evaluate(x, &costs);
      ctx.RecordLayer(costs.total.mean());
      w = Weights(model, costs);
      if (m + 1 == o_.layers) break;
      if (kDecomposed && o_.relabel_every > 0 && (m + 1) % o_.relabel_every == 0 &&
          !ctx.UpdatePrior(BlockEstimate(model, start, x, w))) {
        throw std::runtime_error(
            "relabel_every: the likelihood cannot update its edge prior within a frame");
      }
      std::vector<State> selected = Select(model, x, w, rng);
      Mutate(model, &selected, rng);
      x.swap(selected);
    }
    ctx.SetProposals(DistinctCheapest(model, x, costs.total));
    // Estimate: the weighted mean, per block with its own weights for HD.
    if (!kDecomposed) return WeightedMean(model, x, w.col(0));
    return BlockEstimate(model, start, x, w);
  }

 private:
  // HD's estimate: every link's block the weighted mean under that block's own weights.
  static State BlockEstimate(const BodyModel& model, const State& start,
                             const std::vector<State>& x, const Eigen::MatrixXd& w) {
    const auto& links = model.links();
    State estimate = start;
    for (size_t l = 0; l < links.size(); ++l) {
      WeightedMeanBlock(model, x, w.col(static_cast<Eigen::Index>(l)), links[l].dof_offset,
                        links[l].dof_count, &estimate);
    }
    model.ReflectIntoLimits(&estimate);
    return estimate;
  }

  // The last layer's samples by psi, cheapest first, each at least 0.1 rad (or 20 mm) from every
  // one kept before it on some coordinate, at most kProposals: starts for a later refinement
  // that the weighted mean averaged away.
  static std::vector<State> DistinctCheapest(const BodyModel& model, const std::vector<State>& x,
                                             const Eigen::VectorXd& cost) {
    constexpr size_t kProposals = 8;
    std::vector<int> order(x.size());
    for (size_t j = 0; j < x.size(); ++j) order[j] = static_cast<int>(j);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return cost[a] < cost[b]; });
    const auto& kinds = model.dof_kinds();
    std::vector<State> out;
    for (const int j : order) {
      const bool distinct = std::all_of(out.begin(), out.end(), [&](const State& y) {
        for (int d = 0; d < y.size(); ++d) {
          const double limit = kinds[d] == DofKind::kTranslation ? 20.0 : 0.1;
          if (std::fabs(model.Difference(d, x[j][d], y[d])) > limit) return true;
        }
        return false;
      });
      if (distinct) out.push_back(x[j]);
      if (out.size() == kProposals) break;
    }
    return out;
  }

  void InitialSpread(const BodyModel& model, const SearchContext& ctx, std::vector<State>* x,
                     std::mt19937_64& rng) const {
    std::normal_distribution<double> g(0.0, 1.0);
    const auto& kinds = model.dof_kinds();
    const int root_dofs = model.links()[0].dof_count;
    const int dim = static_cast<int>(x->front().size());
    std::vector<double> sd(dim);
    const Eigen::VectorXd& motion = ctx.recent_motion();
    for (int d = 0; d < dim; ++d) {
      sd[d] = kinds[d] == DofKind::kTranslation ? o_.init_translation_mm
              : d < root_dofs                   ? o_.init_global_rad
                                                : joint_rad_[d];
      if (o_.motion_spread > 0 && motion.size() == dim) {
        sd[d] = std::max(sd[d], o_.motion_spread * motion[d]);
      }
      if (ctx.spread_scale() != 1.0) sd[d] *= ctx.spread_scale();
    }
    // Started from the prediction, the particles take the prediction's hypotheses in turn (a
    // "mixture" prediction's components; otherwise the start alone).
    std::vector<State> centre{x->front()};
    if (ctx.hypotheses().size() > 1 && ctx.prediction().size() == x->front().size() &&
        x->front() == ctx.prediction()) {
      centre = ctx.hypotheses();
    }
    std::vector<std::vector<Eigen::Matrix3d>> frame(centre.size());
    for (size_t k = 0; k < centre.size() && !keeper_.empty(); ++k) {
      frame[k] = OrientationKeeper::ParentFrames(model, centre[k]);
    }
    for (size_t j = 0; j < x->size(); ++j) {
      const size_t k = j % centre.size();
      State& s = (*x)[j];
      s = centre[k];
      for (int d = 0; d < s.size(); ++d) s[d] += sd[d] * g(rng);
      keeper_.Keep(model, frame[k], &s);
      model.ReflectIntoLimits(&s);
    }
  }

  // Eq. (11) for the plain searches (one column), Eq. (12) per link for HD (L columns).
  Eigen::MatrixXd Weights(const BodyModel& model, const CostBatch& costs) const {
    if (!kDecomposed) {
      Eigen::MatrixXd w(costs.total.size(), 1);
      w.col(0) = AnnealedWeights(costs.total, SolveBeta(costs.total, o_.alpha));
      return w;
    }
    if (costs.link.cols() == 0) {
      throw std::runtime_error(
          "decomposed search needs a likelihood with per-link costs "
          "(e.g. ocm with decompose: true)");
    }
    const Eigen::MatrixXd psi = MarginalCosts(model, costs.link, o_.marginal);
    const double shared_beta = o_.per_subspace_beta ? 0.0 : SolveBeta(costs.total, o_.alpha);
    Eigen::MatrixXd w(psi.rows(), psi.cols());
    for (int l = 0; l < psi.cols(); ++l) {
      const double beta = o_.per_subspace_beta ? SolveBeta(psi.col(l), o_.alpha) : shared_beta;
      w.col(l) = AnnealedWeights(psi.col(l), beta);
    }
    return w;
  }

  // Selection. ISA: keep sample j with probability w_j / max w, otherwise replace it by a draw
  // from w (Gall's interaction with epsilon_t = 1 / max w). APF: multinomial resampling, with
  // optional per-coordinate crossover. HD applies the rule to every link's block with that
  // block's weights, which recombines blocks of different samples (crossover by part).
  std::vector<State> Select(const BodyModel& model, const std::vector<State>& x,
                            const Eigen::MatrixXd& w, std::mt19937_64& rng) const {
    const int n = static_cast<int>(x.size());
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<State> out(n, x[0]);
    auto pick = [&](const Eigen::VectorXd& wb, int j) {
      if (kIsa) {
        const double wmax = wb.maxCoeff();
        if (u(rng) < wb[j] / wmax) return j;
      }
      return DrawIndex(wb, rng);
    };
    if (!kDecomposed) {
      const Eigen::VectorXd wb = w.col(0);
      for (int j = 0; j < n; ++j) {
        out[j] = x[pick(wb, j)];
        if (!kIsa && o_.crossover > 0 && u(rng) < o_.crossover) {
          for (int d = 0; d < out[j].size(); ++d) out[j][d] = x[DrawIndex(wb, rng)][d];
        }
      }
      return out;
    }
    const auto& links = model.links();
    std::vector<std::vector<int>> source(n, std::vector<int>(links.size()));
    for (size_t l = 0; l < links.size(); ++l) {
      const Eigen::VectorXd wb = w.col(l);
      for (int j = 0; j < n; ++j) {
        const int src = pick(wb, j);
        source[j][l] = src;
        out[j].segment(links[l].dof_offset, links[l].dof_count) =
            x[src].segment(links[l].dof_offset, links[l].dof_count);
      }
    }
    if (!keeper_.empty()) {
      // A kept link's block was weighted under its source sample's parent rotation: keep the
      // orientation it had there on the recombined sample's parent.
      std::vector<std::vector<Eigen::Matrix3d>> world(n);
      for (int j = 0; j < n; ++j) world[j] = OrientationKeeper::WorldRotations(model, x[j]);
      std::vector<Eigen::Matrix3d> frame(links.size(), Eigen::Matrix3d::Identity());
      for (int j = 0; j < n; ++j) {
        for (const int c : keeper_.kept()) frame[c] = world[source[j][c]][links[c].parent];
        keeper_.Keep(model, frame, &out[j]);
        model.ReflectIntoLimits(&out[j]);
      }
    }
    return out;
  }

  // Adaptive diffusion from the selected set's covariance (Gall: gamma/(N-1) sum ... + delta I).
  void Mutate(const BodyModel& model, std::vector<State>* x, std::mt19937_64& rng) const {
    const int dim = static_cast<int>(x->front().size());
    const auto& kinds = model.dof_kinds();
    std::vector<std::vector<Eigen::Matrix3d>> frame;  // per sample, before the diffusion
    if (!keeper_.empty()) {
      for (const State& s : *x) {
        frame.push_back(OrientationKeeper::ParentFrames(model, s));
      }
    }
    auto regularize = [&](Eigen::MatrixXd* cov, int offset) {
      *cov *= o_.gamma;
      for (int i = 0; i < cov->rows(); ++i) {
        (*cov)(i, i) += kinds[offset + i] == DofKind::kTranslation ? o_.delta_mm2 : o_.delta_rad2;
      }
    };
    if (o_.covariance == "full") {
      Eigen::MatrixXd cov = SampleCovariance(model, *x, 0, dim);
      regularize(&cov, 0);
      Diffuse(cov, 0, x, rng);
    } else {
      for (const LinkInfo& l : model.links()) {
        Eigen::MatrixXd cov = SampleCovariance(model, *x, l.dof_offset, l.dof_count);
        if (o_.covariance == "diagonal") cov = Eigen::MatrixXd(cov.diagonal().asDiagonal());
        regularize(&cov, l.dof_offset);
        Diffuse(cov, l.dof_offset, x, rng);
      }
    }
    for (size_t j = 0; j < x->size(); ++j) {
      if (!keeper_.empty()) keeper_.Keep(model, frame[j], &(*x)[j]);
      model.ReflectIntoLimits(&(*x)[j]);
    }
  }

  AnnealingOptions o_;
  OrientationKeeper keeper_;
  std::vector<double> joint_rad_;  // per coordinate: init_joint_rad, or init_link_rad's value
};

}  // namespace
}  // namespace mocap

// The options help of each variant, with that variant's defaults.
#if MOCAP_ANNEALING_ISA
#define MOCAP_ALPHA_HELP "alpha (0.2): survival-rate target ESS/N of each layer's weights\n"
#else
#define MOCAP_ALPHA_HELP "alpha (0.5): survival-rate target ESS/N of each layer's weights\n"
#endif
#if MOCAP_ANNEALING_DECOMPOSED
#define MOCAP_VARIANT_HELP                                                    \
  "covariance (block): full | block | diagonal\n"                             \
  "beta (per_subspace): per_subspace | shared\n"                              \
  "marginal (chain): chain | conditional\n"                                   \
  "augment_torso (true): the torso's marginal cost includes its children's\n" \
  "torso_chains (false): ... and every link's, the whole limb chains\n"       \
  "relabel_every (0): relabel the observation from the estimate every k layers"
#elif MOCAP_ANNEALING_ISA
#define MOCAP_VARIANT_HELP "covariance (diagonal): full | block | diagonal"
#else
#define MOCAP_VARIANT_HELP                           \
  "covariance (diagonal): full | block | diagonal\n" \
  "crossover (0): per-coordinate crossover probability"
#endif

MOCAP_DEFINE_PLUGIN(
    "search", SearchStage, mocap::AnnealingSearch, MOCAP_SEARCH_NAME, MOCAP_SEARCH_SUMMARY,
    "layers (10), particles (100): the budget is layers x particles per frame\n" MOCAP_ALPHA_HELP
    "gamma (0.4), delta_mm2 (1), delta_rad2 (0.0001): adaptive diffusion\n"
    "init_translation_mm (30), init_global_rad (0.05), init_joint_rad (0.15)\n"
    "init_link_rad ({}): {link: rad}, a link's own first-layer spread instead of init_joint_rad\n"
    "motion_spread (0): first-layer spread at least this times the recent motion per "
    "frame\n"
    "keep_orientation ([]): links whose children keep their world orientation when the link "
    "moves\n" MOCAP_VARIANT_HELP)
