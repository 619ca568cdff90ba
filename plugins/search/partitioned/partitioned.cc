// Search plugin "partitioned": partitioned sampling (MacCormick & Isard, ECCV 2000) down the
// kinematic tree, a third way to use the paper's decomposition (docs/method.md §5d). For each
// partition (link) in topological order — torso first, then head, upper limbs, lower limbs —
// diffuse only that link's block and resample all particles with a weighting function peaked
// on that link: exp(-beta psi_i), psi_i its marginal cost (decomposition.h). A sweep over all
// links is one "layer"; the estimate is the weighted mean under the overall cost psi at the end.
#include <cmath>

#include "mocap/decomposition.h"
#include "mocap/particles.h"
#include "mocap/plugin.h"
#include "mocap/search.h"

namespace mocap {
namespace {

struct PartitionedOptions {
  int layers = 1;      // sweeps over the partitions
  int particles = 50;  // per partition step: a sweep costs particles x links evaluations
  double alpha = 0.5;  // survival-rate target of each partition's weights
  double gamma = 0.4;  // later sweeps diffuse with gamma x the particle covariance of the block
  double init_translation_mm = 20, init_global_rad = 0.03, init_joint_rad = 0.05;
  MarginalOptions marginal;
};

PartitionedOptions ReadOptions(const ConfigNode& node) {
  ConfigReader r(node);
  PartitionedOptions o;
  o.layers = r.Int("layers", o.layers, 1, 100);
  o.particles = r.Int("particles", o.particles, 2, 100000);
  o.alpha = r.Double("alpha", o.alpha, 1e-3, 0.999);
  o.gamma = r.Double("gamma", o.gamma, 0, 10);
  o.init_translation_mm = r.Double("init_translation_mm", o.init_translation_mm, 0, 1e4);
  o.init_global_rad = r.Double("init_global_rad", o.init_global_rad, 0, 10);
  o.init_joint_rad = r.Double("init_joint_rad", o.init_joint_rad, 0, 10);
  o.marginal.augment_torso = r.Bool("augment_torso", o.marginal.augment_torso);
  o.marginal.chain = r.Choice("marginal", "chain", {"chain", "conditional"}) == "chain";
  r.Finish();
  return o;
}

class PartitionedSampling final : public SearchStage {
 public:
  explicit PartitionedSampling(const ConfigNode& node) : o_(ReadOptions(node)) {}

  void Configure(const BodyModel& model, const LikelihoodCapabilities& caps) override {
    if (!caps.per_link_costs) {
      throw std::runtime_error(
          "partitioned sampling needs per-link costs; the likelihood gives "
          "none (set its option decompose: true)");
    }
    links_ = static_cast<int>(model.links().size());
    order_ = TopologicalOrder(model.links());
  }

  // Each sweep: one step per link; plus the final weighting by the overall cost.
  std::int64_t SamplesPerFrame() const override {
    return static_cast<std::int64_t>(o_.particles) * (o_.layers * links_ + 1);
  }

  State Run(const State& start, SearchContext& ctx) override {
    const BodyModel& model = ctx.model();
    const auto& links = model.links();
    const auto& kinds = model.dof_kinds();
    std::vector<State> x(o_.particles, start);
    std::normal_distribution<double> g(0.0, 1.0);
    CostBatch costs;
    for (int m = 0; m < o_.layers; ++m) {
      for (const int l : order_) {
        const int off = links[l].dof_offset, n = links[l].dof_count;
        // Diffuse only this partition: the initial spread in the first sweep, then adaptive.
        if (m == 0) {
          for (State& s : x) {
            for (int d = off; d < off + n; ++d) {
              const double sd = kinds[d] == DofKind::kTranslation ? o_.init_translation_mm
                                : l == 0                          ? o_.init_global_rad
                                                                  : o_.init_joint_rad;
              s[d] += sd * g(ctx.rng());
            }
          }
        } else {
          Eigen::MatrixXd cov = o_.gamma * SampleCovariance(model, x, off, n);
          for (int i = 0; i < n; ++i)
            cov(i, i) += kinds[off + i] == DofKind::kTranslation ? 1.0 : 1e-4;
          Diffuse(cov, off, &x, ctx.rng());
        }
        for (State& s : x) model.ReflectIntoLimits(&s);
        ctx.Evaluate(x, &costs);
        if (costs.link.cols() == 0) {
          throw std::runtime_error("partitioned sampling needs a likelihood with per-link costs");
        }
        const Eigen::VectorXd psi = MarginalCosts(model, costs.link, o_.marginal).col(l);
        const Eigen::VectorXd w = AnnealedWeights(psi, SolveBeta(psi, o_.alpha));
        std::vector<State> resampled(x.size());
        for (State& s : resampled) s = x[DrawIndex(w, ctx.rng())];
        x.swap(resampled);
      }
      ctx.RecordLayer(costs.total.mean());
    }
    // Finish with the full likelihood.
    ctx.Evaluate(x, &costs);
    return WeightedMean(model, x, AnnealedWeights(costs.total, SolveBeta(costs.total, o_.alpha)));
  }

 private:
  PartitionedOptions o_;
  int links_ = 0;           // the model's link count (Configure)
  std::vector<int> order_;  // its links root first (Configure)
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN("search", SearchStage, mocap::PartitionedSampling, "partitioned",
                    "Partitioned sampling down the kinematic tree (MacCormick and Isard 2000)",
                    "layers (1): sweeps over the links; particles (50): per link step\n"
                    "alpha (0.5): survival rate per step; gamma (0.4): adaptive diffusion\n"
                    "init_translation_mm (20), init_global_rad (0.03), init_joint_rad (0.05)\n"
                    "marginal (chain): chain | conditional; augment_torso (true)")
