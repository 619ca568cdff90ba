// The limb_scan proposal stage and ceres_refine's proposals on a synthetic frame, and the sum of
// likelihood terms (/likelihood/add).
#include <gtest/gtest.h>

#include "mocap/likelihood_sum.h"
#include "mocap/metric.h"
#include "mocap/registry.h"
#include "mocap/search.h"
#include "mocap/sequence.h"
#include "test_util.h"

namespace mocap {
namespace {

struct SyntheticFrame {
  std::unique_ptr<PluginRegistry> registry = testing::BuildTreeRegistry();
  std::shared_ptr<BodyModel> model;
  std::unique_ptr<SequenceReader> seq;
  std::shared_ptr<Likelihood> lik;
  LikelihoodCapabilities caps;
  SyntheticFrame() {
    const Json empty = Json::object();
    model = registry->CreateModel("cone_body", ConfigNode(empty, "/model/options"), "/t");
    seq = std::make_unique<SequenceReader>(testing::SyntheticWalk("limb_scan_walk", *model));
    lik = registry->CreateLikelihood("ocm", ConfigNode(empty, "/likelihood/options"), "/t");
    caps.per_link_costs = lik->decomposable();
    caps.links = static_cast<int>(model->links().size());
    caps.distance_transforms = lik->provides_distance_transforms();
  }
  const State& truth() const { return seq->states()[1]; }
  std::shared_ptr<SearchStage> Stage(const std::string& type, const Json& options) const {
    auto stage = registry->CreateSearch(type, ConfigNode(options, "/search/1/options"), "/t");
    stage->Configure(*model, caps);
    return stage;
  }
  double Error(const State& x) const {
    return AbsoluteError(model->ComputeEndpoints(x), model->ComputeEndpoints(truth()));
  }
  // The largest distance of the right arm's four endpoints from the truth's, mm.
  double RightArmError(const State& x) const {
    const Endpoints a = model->ComputeEndpoints(x), b = model->ComputeEndpoints(truth());
    double worst = 0;
    for (int e = kRightUpperArmProximal; e <= kRightLowerArmDistal; ++e) {
      worst = std::max(worst, (a.col(e) - b.col(e)).norm());
    }
    return worst;
  }
};

// The estimate's right arm swung 1 rad forward, out of the local refinement's reach: the scan
// proposes the arm where the foreground shows it, changing that arm's blocks alone, and
// ceres_refine with proposals refines the proposal to the truth, where the plain refinement stays
// with the wrong arm.
TEST(LimbScan, ProposesAnArmTheEstimateLeftBehindAndTheRefinementTakesIt) {
  SyntheticFrame f;
  const int arm = f.model->LinkIndex("right_upper_arm");
  const int forearm = f.model->LinkIndex("right_lower_arm");
  State start = f.truth();
  start[f.model->links()[arm].dof_offset + 1] += 1.0;
  f.model->ReflectIntoLimits(&start);
  testing::Prepare(*f.lik, *f.seq, 1, *f.model, start);
  ASSERT_GT(f.RightArmError(start), 150.0);

  auto scan = f.Stage("limb_scan", Json::object());
  EXPECT_EQ(scan->SamplesPerFrame(), 0);
  SearchContext ctx(*f.model, *f.lik, 1);
  ctx.SetCameras(f.seq->cameras());
  EXPECT_EQ(scan->Run(start, ctx), start);
  EXPECT_EQ(ctx.evaluations(), 0);
  EXPECT_GT(ctx.residual_evaluations(), 4000);  // the geometric tests, two chains
  const std::vector<State>& proposals = ctx.proposals();
  ASSERT_FALSE(proposals.empty());
  ASSERT_LE(proposals.size(), 2u);
  double best = 1e9;
  for (const State& p : proposals) {
    best = std::min(best, f.RightArmError(p));
    // Only one chain's blocks differ from the start.
    int changed = 0;
    for (size_t l = 0; l < f.model->links().size(); ++l) {
      const LinkInfo& info = f.model->links()[l];
      changed += p.segment(info.dof_offset, info.dof_count) !=
                 start.segment(info.dof_offset, info.dof_count);
    }
    EXPECT_LE(changed, 2);
  }
  EXPECT_LT(best, 80.0) << "no proposal put the right arm near the truth";
  const State& right = *std::min_element(
      proposals.begin(), proposals.end(),
      [&](const State& a, const State& b) { return f.RightArmError(a) < f.RightArmError(b); });
  for (const int l : {arm, forearm}) {
    const LinkInfo& info = f.model->links()[l];
    EXPECT_NE(right.segment(info.dof_offset, info.dof_count),
              start.segment(info.dof_offset, info.dof_count));
  }

  // The refinement after the scan: with its proposals, it reaches the arm.
  auto refine_plain = f.Stage("ceres_refine", Json::object());
  auto refine = f.Stage("ceres_refine", {{"proposals", 2}});
  EXPECT_EQ(refine->SamplesPerFrame(), 4);  // start, estimate, two proposals at most
  SearchContext plain_ctx(*f.model, *f.lik, 1);
  plain_ctx.SetCameras(f.seq->cameras());
  const State plain = refine_plain->Run(start, plain_ctx);
  const State taken = refine->Run(start, ctx);
  EXPECT_GT(f.RightArmError(plain), 100.0) << "the plain refinement reached the arm anyway";
  EXPECT_LT(f.RightArmError(taken), 60.0);
  EXPECT_LT(f.RightArmError(taken), 0.5 * f.RightArmError(plain));
  CostBatch psi;
  f.lik->Evaluate({plain, taken}, &psi);
  EXPECT_LT(psi.total[1], psi.total[0]);  // kept because the likelihood prefers it
  EXPECT_LE(ctx.evaluations(), refine->SamplesPerFrame());

  // With a temporal term towards the prediction (the start), the proposal's arm is not pulled
  // back to where the prediction has it; the coordinates it did not change still are.
  auto held = f.Stage("ceres_refine", {{"proposals", 2}, {"temporal_weight", 10.0}});
  SearchContext held_ctx(*f.model, *f.lik, 1);
  held_ctx.SetCameras(f.seq->cameras());
  held_ctx.SetPrediction(start);
  held_ctx.SetProposals(proposals);
  EXPECT_LT(f.RightArmError(held->Run(start, held_ctx)), 60.0);
}

TEST(LimbScan, ChainsAreCheckedAgainstTheModel) {
  SyntheticFrame f;
  auto error = [&](const std::string& type, const Json& options) -> std::string {
    try {
      f.Stage(type, options);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(error("limb_scan", {{"chains", Json::array({Json::array({"left_upper_arm", "tail"})})}})
                .find("/search/1/options/chains/0/1: the model has no link \"tail\""),
            std::string::npos);
  EXPECT_NE(error("limb_scan", {{"chains", Json::array({Json::array({"torso"})})}})
                .find("/search/1/options/chains/0/0"),
            std::string::npos);
  EXPECT_NE(error("limb_scan", {{"chains", "arms"}}).find("/search/1/options/chains"),
            std::string::npos);
  EXPECT_NE(error("limb_scan", {{"margin", 2}}).find("/search/1/options/margin"),
            std::string::npos);
  EXPECT_EQ(error("limb_scan",
                  {{"chains", Json::array({Json::array({"left_upper_leg", "left_lower_leg"})})}}),
            "");
  EXPECT_NE(error("ceres_refine", {{"method", "psi"}, {"proposals", 1}})
                .find("/search/1/options/proposals: proposals need the contour method"),
            std::string::npos);
}

// /likelihood/add: the costs are the primary's plus each term's times its weight, per link too;
// the observation is the primary's.
TEST(SumLikelihood, AddsEachTermTimesItsWeight) {
  SyntheticFrame f;
  const Json empty = Json::object();
  auto sil = f.registry->CreateLikelihood("silhouette", ConfigNode(empty, "/o"), "/t");
  auto ocm = f.registry->CreateLikelihood("ocm", ConfigNode(empty, "/o"), "/t");
  SumLikelihood sum(ocm, {{0.5, sil}});
  testing::Prepare(sum, *f.seq, 1, *f.model, f.truth());
  State off = f.truth();
  off[0] += 60;
  const std::vector<State> poses{f.truth(), off};
  CostBatch a, b, s;
  ocm->Evaluate(poses, &a);
  sil->Evaluate(poses, &b);
  sum.Evaluate(poses, &s);
  EXPECT_TRUE(s.total.isApprox(a.total + 0.5 * b.total));
  EXPECT_TRUE(s.link.isApprox(a.link + 0.5 * b.link));
  EXPECT_GT(b.total[1], b.total[0]);  // the silhouette term sees the shift
  EXPECT_TRUE(sum.decomposable());
  EXPECT_TRUE(sum.provides_distance_transforms());
  EXPECT_EQ(sum.Observation(0).fragments.size(), ocm->Observation(0).fragments.size());
}

TEST(SumLikelihood, TermsAreCheckedWithTheirPath) {
  auto error = [](const Json& add) -> std::string {
    try {
      ReadLikelihoodTerms(ConfigNode(add, "/likelihood/add"));
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(error(Json::array()).find("/likelihood/add: must be a non-empty list"),
            std::string::npos);
  EXPECT_NE(error({{{"weight", 1}}}).find("/likelihood/add/0/type"), std::string::npos);
  EXPECT_NE(error({{{"type", "silhouette"}, {"weight", -1}}}).find("/likelihood/add/0/weight"),
            std::string::npos);
  EXPECT_NE(error({{{"type", "silhouette"}, {"scale", 1}}}).find("/likelihood/add/0/scale"),
            std::string::npos);
  const auto ok =
      ReadLikelihoodTerms(ConfigNode(Json{{{"type", "silhouette"}}}, "/likelihood/add"));
  ASSERT_EQ(ok.size(), 1u);
  EXPECT_EQ(ok[0].weight, 1.0);
  EXPECT_EQ(ok[0].type_pointer, "/likelihood/add/0/type");
}

}  // namespace
}  // namespace mocap
