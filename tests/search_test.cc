// The search plugins on synthetic costs with a known optimum, and the conformance suite that
// every search plugin of the build passes.
#include "mocap/search.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <regex>

#include "mocap/body_model.h"
#include "mocap/decomposition.h"
#include "mocap/likelihood.h"
#include "mocap/particles.h"
#include "mocap/skeleton.h"
#include "test_util.h"

namespace mocap {
namespace {

// A cost that is a sum of per-link terms: phi_l(X) = sum over the link's coordinates of
// ((x_d - target_d) / scale_d)^2, total = mean over links. No images involved.
class QuadraticLikelihood : public Likelihood {
 public:
  QuadraticLikelihood(const BodyModel& model, State target, bool per_link = true)
      : model_(model), target_(std::move(target)), per_link_(per_link) {}
  void PrepareSequence(const SequenceInput&, const BodyModel&) override {}
  void PrepareFrame(const FrameInput&, const State&) override {}
  bool decomposable() const override { return per_link_; }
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
    if (!per_link_) out->link.resize(0, 0);
  }
  double Cost(const State& x) const {
    CostBatch b;
    Evaluate({x}, &b);
    return b.total[0];
  }

 private:
  const BodyModel& model_;
  State target_;
  bool per_link_;
};

// A search stage as the tracker makes it: created, then configured with the model and the
// likelihood's capabilities.
std::shared_ptr<SearchStage> MakeStage(const PluginRegistry& registry, const std::string& type,
                                       const Json& options, const BodyModel& model,
                                       const Likelihood& likelihood) {
  auto stage =
      registry.CreateSearch(type, ConfigNode(options, "/search/0/options"), "/search/0/type");
  stage->Configure(model, {likelihood.decomposable(), static_cast<int>(model.links().size())});
  return stage;
}

struct Fixture {
  std::unique_ptr<PluginRegistry> registry = testing::BuildTreeRegistry();
  std::shared_ptr<BodyModel> model;
  State target, start;
  explicit Fixture(const Json& model_options = Json::object()) {
    model = registry->CreateModel("cone_body", ConfigNode(model_options, "/model/options"),
                                  "/model/type");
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
    QuadraticLikelihood lik(*model, target);
    auto search = MakeStage(*registry, type, options, *model, lik);
    double sum = 0;
    for (int s = 0; s < seeds; ++s) {
      SearchContext ctx(*model, lik, 100 + s);
      const State x = search->Run(start, ctx);
      EXPECT_EQ(ctx.evaluations(), search->SamplesPerFrame()) << type;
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
  auto isa = MakeStage(*f.registry, "isa", options, *f.model, lik);
  SearchContext ctx(*f.model, lik, 7);
  const State x = isa->Run(f.start, ctx);
  for (int d = 0; d < x.size(); ++d)
    EXPECT_NEAR(x[d], f.target[d], d < 3 ? 30.0 : 0.05) << "coordinate " << d;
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
  auto hd = MakeStage(*f.registry, "hd_isa", options, *f.model, lik);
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
  auto refine = MakeStage(*f.registry, "ceres_refine", options, *f.model, lik);
  SearchContext ctx(*f.model, lik, 1);
  const State x = refine->Run(f.start, ctx);
  EXPECT_LT(lik.Cost(x), 0.01 * lik.Cost(f.start));
  EXPECT_GT(ctx.evaluations(), 0);
}

// ---- Conformance: every search plugin of the build ------------------------------------------

// The search plugins of the build. A fixed list (test parameters are made before main, where
// loading plugins is not safe); EverySearchPluginIsInTheSuite keeps it complete.
const std::vector<std::string>& SearchPlugins() {
  static const std::vector<std::string> names{"apf",    "ceres_refine", "hd_apf",
                                              "hd_isa", "isa",          "partitioned"};
  return names;
}

TEST(SearchConformanceSuite, EverySearchPluginIsInTheSuite) {
  std::vector<std::string> found;
  const auto registry = testing::BuildTreeRegistry();
  for (const auto& p : registry->plugins()) {
    if (p.kind == "search") found.push_back(p.name);
  }
  std::sort(found.begin(), found.end());
  // limb_scan proposes poses for a later stage and returns its start, and flow follows the
  // motion between two frames' images: neither has an optimum of its own to find within one
  // frame. They are tested in limb_scan_test.cc and flow_test.cc.
  for (const char* name : {"limb_scan", "flow"})
    found.erase(std::remove(found.begin(), found.end(), name), found.end());
  EXPECT_EQ(found, SearchPlugins()) << "add new search plugins to SearchPlugins()";
}

// Local refinements report an upper bound of their evaluations (the line search may stop early);
// sampling searches report exactly what they evaluate.
bool ReportsABound(const std::string& type) { return type == "ceres_refine"; }

// A budget that finds the optimum from the fixture's start (40 mm, 0.12 rad off everywhere):
// the defaults, except one sweep of partitioned sampling (spread 20 mm, 0.03-0.05 rad) is too
// little to walk that far.
Json ConformanceOptions(const std::string& type) {
  if (type == "partitioned") return {{"layers", 4}};
  return Json::object();
}

class SearchConformance : public ::testing::TestWithParam<std::string> {};

// On the 10-link and the 12-link body (with ankles), with the plugin's default options: the
// estimate is much better than the start, and the evaluations made are the ones reported.
TEST_P(SearchConformance, FindsTheKnownOptimumAndReportsItsEvaluations) {
  for (const Json& model_options : {Json::object(), Json{{"ankles", true}}}) {
    Fixture f(model_options);
    QuadraticLikelihood lik(*f.model, f.target);
    auto stage = MakeStage(*f.registry, GetParam(), ConformanceOptions(GetParam()), *f.model, lik);
    SearchContext ctx(*f.model, lik, 5);
    const State x = stage->Run(f.start, ctx);
    EXPECT_EQ(x.size(), f.model->StateSize());
    EXPECT_LT(lik.Cost(x), 0.5 * lik.Cost(f.start)) << model_options.dump();
    if (ReportsABound(GetParam())) {
      EXPECT_LE(ctx.evaluations(), stage->SamplesPerFrame()) << model_options.dump();
      EXPECT_GT(ctx.evaluations(), 0);
    } else {
      EXPECT_EQ(ctx.evaluations(), stage->SamplesPerFrame()) << model_options.dump();
    }
  }
}

TEST_P(SearchConformance, SameSeedSameEstimate) {
  Fixture f;
  QuadraticLikelihood lik(*f.model, f.target);
  auto stage = MakeStage(*f.registry, GetParam(), Json::object(), *f.model, lik);
  SearchContext a(*f.model, lik, 21), b(*f.model, lik, 21);
  EXPECT_EQ(stage->Run(f.start, a), stage->Run(f.start, b));
}

// A stage that weights subspaces by per-link costs refuses, at configuration, a likelihood that
// has none; the others work with it.
TEST_P(SearchConformance, RefusesALikelihoodWithoutPerLinkCostsOnlyWhenItNeedsThem) {
  Fixture f;
  QuadraticLikelihood plain(*f.model, f.target, /*per_link=*/false);
  auto stage = f.registry->CreateSearch(GetParam(), ConfigNode(Json::object(), "/o"), "/t");
  const bool needs_links =
      GetParam() == "hd_isa" || GetParam() == "hd_apf" || GetParam() == "partitioned";
  bool refused = false;
  try {
    stage->Configure(*f.model, {false, static_cast<int>(f.model->links().size())});
  } catch (const std::exception& e) {
    refused = true;
    EXPECT_NE(std::string(e.what()).find("per-link costs"), std::string::npos) << e.what();
  }
  EXPECT_EQ(refused, needs_links);
  if (!refused) {
    SearchContext ctx(*f.model, plain, 3);
    EXPECT_LT(plain.Cost(stage->Run(f.start, ctx)), plain.Cost(f.start));
  }
}

// The help's "key (default)" pairs are the defaults: setting each key to the value the help
// names gives the same search as not setting it (same budget, same estimate for one seed).
TEST_P(SearchConformance, HelpMatchesTheDefaults) {
  Fixture f;
  QuadraticLikelihood lik(*f.model, f.target);
  const PluginRecord* record = f.registry->Find("search", GetParam());
  ASSERT_NE(record, nullptr);
  const Json small = {{"layers", 2}, {"particles", 12}};
  auto budget = [&](Json o) {
    if (GetParam() != "ceres_refine") o.update(small);
    return o;
  };
  auto reference = MakeStage(*f.registry, GetParam(), budget(Json::object()), *f.model, lik);
  SearchContext ctx_ref(*f.model, lik, 8);
  const State expected = reference->Run(f.start, ctx_ref);
  const std::regex pair(R"(([a-z_0-9]+) \(([^)]+)\))");
  int checked = 0;
  for (std::sregex_iterator it(record->options_help.begin(), record->options_help.end(), pair), end;
       it != end; ++it) {
    const std::string key = (*it)[1], text = (*it)[2];
    if (small.contains(key) && GetParam() != "ceres_refine") continue;
    Json value = Json::parse(text, nullptr, false);
    if (value.is_discarded()) value = text;  // a bare word: a choice
    Json options = budget(Json::object());
    options[key] = value;
    auto stage = MakeStage(*f.registry, GetParam(), options, *f.model, lik);
    SearchContext ctx(*f.model, lik, 8);
    EXPECT_EQ(stage->SamplesPerFrame(), reference->SamplesPerFrame()) << key << " = " << text;
    EXPECT_EQ(stage->Run(f.start, ctx), expected) << key << " = " << text << " is not the default";
    ++checked;
  }
  EXPECT_GT(checked, 0) << "no \"key (default)\" pairs in the help of " << GetParam();
}

// Options that do not apply to a variant are errors naming the key, not silent no-ops.
TEST(AnnealingSearch, RefusesOptionsOfOtherVariants) {
  auto registry = testing::BuildTreeRegistry();
  auto error = [&](const std::string& type, const Json& options) -> std::string {
    try {
      registry->CreateSearch(type, ConfigNode(options, "/search/0/options"), "/search/0/type");
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(error("hd_isa", {{"crossover", 0.5}}),
            "/search/0/options/crossover: applies to apf only, not to hd_isa");
  EXPECT_NE(error("isa", {{"crossover", 0.5}}), "");
  EXPECT_EQ(error("apf", {{"crossover", 0.5}}), "");
  EXPECT_EQ(error("isa", {{"beta", "shared"}}),
            "/search/0/options/beta: applies to hd_isa and hd_apf only, not to isa");
  EXPECT_NE(error("apf", {{"marginal", "chain"}}), "");
  EXPECT_EQ(error("hd_apf", {{"augment_torso", false}}), "");
}

// The first layer's samples, as a likelihood sees them.
class FirstLayerRecorder : public QuadraticLikelihood {
 public:
  using QuadraticLikelihood::QuadraticLikelihood;
  void Evaluate(const std::vector<State>& poses, CostBatch* out) const override {
    if (first_.empty()) first_ = poses;
    QuadraticLikelihood::Evaluate(poses, out);
  }
  mutable std::vector<State> first_;
};

// init_link_rad: that link's first-layer spread instead of init_joint_rad. keep_orientation:
// a spread of the torso alone leaves its children pointing where they did in the start.
TEST(AnnealingSearch, PerLinkSpreadsAndKeptOrientationsShapeTheFirstLayer) {
  Fixture f;
  const int arm = f.model->LinkIndex("left_upper_arm"), leg = f.model->LinkIndex("left_upper_leg");
  const LinkInfo& a = f.model->links()[arm];
  const LinkInfo& g = f.model->links()[leg];
  auto first_layer = [&](const std::string& type, const Json& options) {
    FirstLayerRecorder lik(*f.model, f.target);
    Json o = {{"layers", 1}, {"particles", 2000}, {"init_joint_rad", 0.02}};
    o.update(options);
    auto stage = MakeStage(*f.registry, type, o, *f.model, lik);
    SearchContext ctx(*f.model, lik, 3);
    stage->Run(f.target, ctx);
    return lik.first_;
  };
  auto spread = [&](const std::vector<State>& x, int d) {
    double m = 0, v = 0;
    for (const State& s : x) m += s[d] / x.size();
    for (const State& s : x) v += (s[d] - m) * (s[d] - m) / (x.size() - 1);
    return std::sqrt(v);
  };
  for (const char* type : {"isa", "hd_isa"}) {
    const auto x = first_layer(type, {{"init_link_rad", {{"left_upper_arm", 0.2}}}});
    EXPECT_NEAR(spread(x, a.dof_offset + 1), 0.2, 0.02) << type;
    EXPECT_NEAR(spread(x, g.dof_offset + 1), 0.02, 0.003) << type;
  }
  // The torso turns by 0.2 rad; with its children kept, the arm's and thigh's world rotations
  // are the start's (their own spread is 0), without, they turn with it.
  const Json turn = {{"init_joint_rad", 0.0}, {"init_global_rad", 0.2}, {"init_translation_mm", 0}};
  Json kept = turn;
  kept["keep_orientation"] = {"torso"};
  const auto start_world = OrientationKeeper::WorldRotations(*f.model, f.target);
  // The share of samples whose link has the start's world rotation (a kept angle that leaves
  // the joint's limits is reflected back, so not every sample can keep it).
  auto unchanged = [&](const std::vector<State>& x, int link) {
    double n = 0;
    for (const State& s : x) {
      const auto w = OrientationKeeper::WorldRotations(*f.model, s);
      n += (w[link] - start_world[link]).norm() < 1e-9 ? 1.0 / x.size() : 0.0;
    }
    return n;
  };
  for (const char* type : {"isa", "hd_isa"}) {
    const auto free = first_layer(type, turn), held = first_layer(type, kept);
    for (const int link : {arm, leg}) {
      EXPECT_EQ(unchanged(free, link), 0.0) << type;
      EXPECT_GT(unchanged(held, link), 0.9) << type;
    }
  }
  // Names the model lacks are errors at the option's entry.
  auto error = [&](const Json& options) -> std::string {
    QuadraticLikelihood lik(*f.model, f.target);
    try {
      MakeStage(*f.registry, "hd_isa", options, *f.model, lik);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(
      error({{"keep_orientation", {"torso", "tail"}}}).find("/search/0/options/keep_orientation/1"),
      std::string::npos);
  EXPECT_NE(
      error({{"init_link_rad", {{"tail", 0.1}}}}).find("/search/0/options/init_link_rad/tail"),
      std::string::npos);
  EXPECT_NE(error({{"init_link_rad", {{"torso", 0.1}}}}).find("init_global_rad"),
            std::string::npos);
  EXPECT_NE(error({{"init_link_rad", {{"head", -1}}}}).find("init_link_rad/head"),
            std::string::npos);
}

// A mixture prediction's hypotheses: started from the prediction, the first layer is drawn
// around each hypothesis in turn; a stage that starts elsewhere (after another stage) ignores
// them.
TEST(AnnealingSearch, TheFirstLayerIsDrawnAroundEachHypothesisInTurn) {
  Fixture f;
  State other = f.target;
  other[3] += 0.5;  // the heading half a radian on
  for (const char* type : {"isa", "hd_isa"}) {
    // The first layer of a run from `start`, with the prediction's two hypotheses.
    auto first_layer = [&](const State& start) {
      FirstLayerRecorder lik(*f.model, f.target);
      auto stage =
          MakeStage(*f.registry, type,
                    {{"layers", 1}, {"particles", 400}, {"init_global_rad", 0.01}}, *f.model, lik);
      SearchContext ctx(*f.model, lik, 5);
      ctx.SetPrediction(f.target);
      ctx.SetHypotheses({f.target, other});
      stage->Run(start, ctx);
      return lik.first_;
    };
    const std::vector<State> from_prediction = first_layer(f.target);
    ASSERT_EQ(from_prediction.size(), 400u);
    for (size_t j = 0; j < from_prediction.size(); ++j) {
      const double centre = (j % 2 == 0 ? f.target : other)[3];
      EXPECT_NEAR(from_prediction[j][3], centre, 0.06) << type << " sample " << j;
    }
    for (const State& s : first_layer(f.start)) EXPECT_NEAR(s[3], f.start[3], 0.06) << type;
  }
}

// relabel_every k: after every k-th layer but the last, the prior is updated from the current
// block estimate; a likelihood that cannot is an error, not a silent no-op.
TEST(AnnealingSearch, RelabelsTheObservationEveryKLayersFromItsEstimate) {
  Fixture f;
  QuadraticLikelihood lik(*f.model, f.target);
  for (const char* type : {"hd_isa", "hd_apf"}) {
    for (int k : {1, 2, 3}) {
      auto stage =
          MakeStage(*f.registry, type, {{"layers", 7}, {"particles", 30}, {"relabel_every", k}},
                    *f.model, lik);
      SearchContext ctx(*f.model, lik, 4);
      std::vector<double> distances;  // of each relabelling pose from the target
      ctx.SetPriorUpdate([&](const State& x) {
        distances.push_back((x - f.target).norm());
        return true;
      });
      stage->Run(f.start, ctx);
      EXPECT_EQ(ctx.prior_updates(), 6 / k) << type << " k " << k;
      ASSERT_EQ(static_cast<int>(distances.size()), 6 / k);
      // The estimates it relabels from approach the optimum.
      EXPECT_LT(distances.back(), (f.start - f.target).norm()) << type;
    }
    auto stage = MakeStage(*f.registry, type,
                           {{"layers", 3}, {"particles", 10}, {"relabel_every", 1}}, *f.model, lik);
    SearchContext cannot(*f.model, lik, 4);  // no SetPriorUpdate: the likelihood cannot relabel
    EXPECT_THROW(stage->Run(f.start, cannot), std::runtime_error) << type;
  }
  auto registry = testing::BuildTreeRegistry();
  EXPECT_THROW(registry->CreateSearch("isa", ConfigNode(Json{{"relabel_every", 2}}, "/o"), "/t"),
               ConfigError);
}

INSTANTIATE_TEST_SUITE_P(EverySearchPlugin, SearchConformance, ::testing::ValuesIn(SearchPlugins()),
                         [](const auto& info) { return info.param; });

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
  // With the whole limb chains the torso's cost is every link's: all bits.
  o.torso_chains = true;
  const Eigen::MatrixXd chains = MarginalCosts(*f.model, phi, o);
  EXPECT_EQ(chains(0, 0), std::pow(2.0, L) - 1);
  EXPECT_EQ(chains(0, 3), 8 + 4 + 1);  // the limbs' own costs are unchanged
  o.torso_chains = false;
  o.chain = false;
  o.augment_torso = false;
  EXPECT_EQ(MarginalCosts(*f.model, phi, o), phi);
  // With the chest (link 12, on the torso; head 1 and upper arms 2, 4 on it): the torso adds
  // what it added before and the chest; the chest adds the head and the upper arms; the head's
  // chain runs through the chest to the torso.
  BodyDimensions d;
  d.ankles = d.chest = true;
  const KinematicSkeleton chest(d);
  Eigen::MatrixXd bits(1, 13);
  for (int l = 0; l < 13; ++l) bits(0, l) = std::pow(2.0, l);
  const Eigen::MatrixXd split = MarginalCosts(chest, bits, MarginalOptions());
  EXPECT_EQ(split(0, 0), 1 + 2 + 4 + 16 + 64 + 256 + 4096);
  EXPECT_EQ(split(0, 12), 4096 + 2 + 4 + 16 + 1);  // chest~ + the torso's raw cost
  EXPECT_EQ(split(0, 1), 2 + 4096 + 1);
  EXPECT_EQ(split(0, 7), 128 + 64 + 1);  // a leg's chain is unchanged
}

}  // namespace
}  // namespace mocap
