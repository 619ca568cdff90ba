// The search plugins on synthetic costs with a known optimum.
#include <gtest/gtest.h>

#include "mocap/body_model.h"
#include "mocap/decomposition.h"
#include "mocap/likelihood.h"
#include "mocap/search.h"
#include "test_util.h"

namespace mocap {
namespace {

// A cost that is a sum of per-link terms: phi_l(X) = sum over the link's coordinates of
// ((x_d - target_d) / scale_d)^2, total = mean over links. No images involved.
class QuadraticLikelihood : public Likelihood {
 public:
  QuadraticLikelihood(const BodyModel& model, State target) : model_(model), target_(std::move(target)) {}
  void PrepareFrame(const FrameInput&, const BodyModel&, const State&) override {}
  bool decomposable() const override { return true; }
  ObservationView Observation(int) const override { return {}; }
  void Evaluate(const std::vector<State>& poses, CostBatch* out) const override {
    const auto& links = model_.links();
    out->total.setZero(poses.size());
    out->link.setZero(poses.size(), links.size());
    for (size_t j = 0; j < poses.size(); ++j) {
      for (size_t l = 0; l < links.size(); ++l) {
        double c = 0;
        for (int d = links[l].dof_offset; d < links[l].dof_offset + links[l].dof_count; ++d) {
          const double scale = model_.dof_kinds()[d] == DofKind::kTranslation ? 50.0 : 0.1;
          const double r = (poses[j][d] - target_[d]) / scale;
          c += r * r;
        }
        out->link(j, l) = c;
        out->total[j] += c / links.size();
      }
    }
  }
  double Cost(const State& x) const {
    CostBatch b;
    Evaluate({x}, &b);
    return b.total[0];
  }

 private:
  const BodyModel& model_;
  State target_;
};

struct Fixture {
  std::unique_ptr<PluginRegistry> registry = testing::BuildTreeRegistry();
  std::shared_ptr<BodyModel> model;
  State target, start;
  Fixture() {
    const Json empty = Json::object();
    model = registry->CreateModel("cone_body", ConfigNode(empty, "/model/options"), "/model/type");
    target = model->DefaultPose();
    // A pose away from the limits; the start is off by 40 mm and 0.12 rad on every coordinate.
    for (int d = 3; d < target.size(); ++d) target[d] += 0.1 * ((d % 3) - 1);
    target[model->links()[3].dof_offset] = 0.8;  // elbow bent
    model->ReflectIntoLimits(&target);
    start = target;
    for (int d = 0; d < start.size(); ++d) start[d] += (d < 3 ? 40.0 : 0.12) * (d % 2 ? 1 : -1);
    model->ReflectIntoLimits(&start);
  }
  // The cost of `type`'s estimate, averaged over seeds.
  double MeanCost(const std::string& type, int layers, int particles, int seeds = 3) {
    const Json options = {{"layers", layers}, {"particles", particles}};
    auto search = registry->CreateSearch(type, ConfigNode(options, "/options"), "/type");
    QuadraticLikelihood lik(*model, target);
    double sum = 0;
    for (int s = 0; s < seeds; ++s) {
      SearchContext ctx(*model, lik, 100 + s);
      const State x = search->Run(start, ctx);
      if (type != "partitioned") {
        EXPECT_EQ(ctx.evaluations(), layers * particles);
      }
      sum += lik.Cost(x);
    }
    return sum / seeds;
  }
};

TEST(AnnealingSearch, IsaFindsTheKnownOptimum) {
  Fixture f;
  QuadraticLikelihood lik(*f.model, f.target);
  const double start_cost = lik.Cost(f.start);
  const double cost = f.MeanCost("isa", 20, 200);
  EXPECT_LT(cost, 0.05 * start_cost) << "start " << start_cost;
  // And the estimate itself is near the target: within 0.6 and 0.5 cost scales per coordinate
  // (30 mm, 0.05 rad), from a start 0.8 and 1.2 scales away.
  const Json options = {{"layers", 20}, {"particles", 200}};
  auto isa = f.registry->CreateSearch("isa", ConfigNode(options, "/o"), "/t");
  SearchContext ctx(*f.model, lik, 7);
  const State x = isa->Run(f.start, ctx);
  for (int d = 0; d < x.size(); ++d) EXPECT_NEAR(x[d], f.target[d], d < 3 ? 30.0 : 0.05) << "coordinate " << d;
}

TEST(AnnealingSearch, EveryVariantImprovesOnTheStart) {
  Fixture f;
  QuadraticLikelihood lik(*f.model, f.target);
  const double start_cost = lik.Cost(f.start);
  for (const char* type : {"isa", "apf", "hd_isa", "hd_apf", "partitioned"}) {
    EXPECT_LT(f.MeanCost(type, 10, 100, 2), 0.5 * start_cost) << type;
  }
}

TEST(AnnealingSearch, SameSeedSameEstimate) {
  Fixture f;
  QuadraticLikelihood lik(*f.model, f.target);
  const Json options = {{"layers", 5}, {"particles", 40}};
  auto hd = f.registry->CreateSearch("hd_isa", ConfigNode(options, "/o"), "/t");
  SearchContext a(*f.model, lik, 9), b(*f.model, lik, 9), c(*f.model, lik, 10);
  const State xa = hd->Run(f.start, a), xb = hd->Run(f.start, b), xc = hd->Run(f.start, c);
  EXPECT_EQ(xa, xb);
  EXPECT_NE(xa, xc);
}

// The paper's claim in its cleanest setting: on a cost that is a sum of per-subspace terms,
// decomposed ISA reaches a given cost with clearly fewer evaluations than ISA.
TEST(AnnealingSearch, DecomposedIsaNeedsFewerEvaluationsOnASeparableCost) {
  Fixture f;
  const int layers = 10;
  const double hd_cost = f.MeanCost("hd_isa", layers, 25);
  int isa_particles = 0;
  for (int n : {25, 50, 100, 200, 400}) {
    if (f.MeanCost("isa", layers, n) <= hd_cost) {
      isa_particles = n;
      break;
    }
  }
  // ISA needs at least 4x the evaluations of HD (or does not get there within 16x).
  EXPECT_TRUE(isa_particles == 0 || isa_particles >= 100)
      << "HD cost at 25 particles " << hd_cost << "; ISA matched it with " << isa_particles;
}

TEST(CeresRefine, ConvergesOnASmoothCostFromANearbyStart) {
  Fixture f;
  QuadraticLikelihood lik(*f.model, f.target);
  const Json options = {{"iterations", 30}};
  auto refine = f.registry->CreateSearch("ceres_refine", ConfigNode(options, "/o"), "/t");
  SearchContext ctx(*f.model, lik, 1);
  const State x = refine->Run(f.start, ctx);
  EXPECT_LT(lik.Cost(x), 0.01 * lik.Cost(f.start));
  EXPECT_GT(ctx.evaluations(), 0);
}

TEST(Decomposition, MarginalCostsFollowTheKinematicChain) {
  Fixture f;
  const int L = static_cast<int>(f.model->links().size());
  Eigen::MatrixXd phi = Eigen::MatrixXd::Zero(1, L);
  for (int l = 0; l < L; ++l) phi(0, l) = std::pow(2.0, l);  // distinct bits per link
  MarginalOptions o;
  const Eigen::MatrixXd psi = MarginalCosts(*f.model, phi, o);
  // torso~ = torso + head + both upper arms + both upper legs (links 0, 1, 2, 4, 6, 8).
  EXPECT_EQ(psi(0, 0), 1 + 2 + 4 + 16 + 64 + 256);
  // left lower arm (3): itself + left upper arm (2) + torso (0), raw.
  EXPECT_EQ(psi(0, 3), 8 + 4 + 1);
  o.chain = false;
  o.augment_torso = false;
  EXPECT_EQ(MarginalCosts(*f.model, phi, o), phi);
}

}  // namespace
}  // namespace mocap
