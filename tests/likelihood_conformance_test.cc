// Properties every likelihood plugin has (likelihood.h), checked on a synthesized 2-frame walk:
// determinism (thread count, batch composition), an overall cost independent of the prior,
// camera weights that are a distribution over cameras (Eq. 5), a minimum at the true pose, and
// no state carried from one frame to the next.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <regex>
#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/likelihood.h"
#include "mocap/sequence.h"
#include "test_util.h"

namespace mocap {
namespace {

// Every likelihood plugin of the build tree. A fixed list, not the registry's: the parameter
// generator runs at static initialisation, where loading plugins is not safe.
// EveryLikelihoodPluginIsInTheSuite keeps it complete.
const std::vector<std::string>& LikelihoodPlugins() {
  static const std::vector<std::string> names{"appearance", "ocm", "silhouette"};
  return names;
}

// Whether a plugin shares the observation out by the paper's edge prior (Eqs. 4-9: a prior pose
// X-bar per frame, camera weights P(c|l), a `decompose` switch). The appearance term decomposes
// by construction instead (every surface point is one link's), and learns its colours from the
// first frame's prior, so the tests of those properties do not apply to it.
bool DecomposesByTheEdgePrior(const std::string& name) { return name != "appearance"; }

TEST(LikelihoodConformanceSuite, EveryLikelihoodPluginIsInTheSuite) {
  std::vector<std::string> found;
  const auto registry = testing::BuildTreeRegistry();
  for (const auto& p : registry->plugins()) {
    if (p.kind == "likelihood") found.push_back(p.name);
  }
  std::sort(found.begin(), found.end());
  EXPECT_EQ(found, LikelihoodPlugins()) << "add new likelihood plugins to LikelihoodPlugins()";
}

class LikelihoodConformance : public ::testing::TestWithParam<std::string> {
 protected:
  static void SetUpTestSuite() {
    registry_ = testing::BuildTreeRegistry().release();
    const Json empty = Json::object();
    model_ = registry_->CreateModel("cone_body", ConfigNode(empty, "/m"), "/t");
    seq_ = new SequenceReader(testing::SyntheticWalk("likelihood_walk", *model_));
  }
  static void TearDownTestSuite() {
    delete seq_;
    model_.reset();
    delete registry_;
  }

  std::shared_ptr<Likelihood> Make() const {
    const Json options = Json::object();
    return registry_->CreateLikelihood(GetParam(), ConfigNode(options, "/likelihood/options"),
                                       "/t");
  }
  // Frame 1 prepared as the tracker does, with frame 0's pose as the prediction X-bar.
  std::shared_ptr<Likelihood> Prepared(const State& prior) const {
    auto lik = Make();
    testing::Prepare(*lik, *seq_, 1, *model_, prior);
    return lik;
  }
  const State& truth() const { return seq_->states()[1]; }
  const State& prediction() const { return seq_->states()[0]; }
  // A spread of poses around the truth: shifts and bends of every link.
  std::vector<State> Poses(int n) const {
    std::vector<State> poses;
    const auto& links = model_->links();
    for (int j = 0; j < n; ++j) {
      State x = truth();
      x[j % 3] += 7.0 * j;
      x[links[1 + j % (links.size() - 1)].dof_offset] += 0.04 * j;
      model_->ReflectIntoLimits(&x);
      poses.push_back(x);
    }
    return poses;
  }

  static PluginRegistry* registry_;
  static std::shared_ptr<BodyModel> model_;
  static SequenceReader* seq_;
};
PluginRegistry* LikelihoodConformance::registry_ = nullptr;
std::shared_ptr<BodyModel> LikelihoodConformance::model_;
SequenceReader* LikelihoodConformance::seq_ = nullptr;

// (a) The costs do not depend on the thread count (of PrepareFrame or Evaluate) nor on the
// batch a pose is evaluated in: bit-identical.
TEST_P(LikelihoodConformance, CostsDoNotDependOnThreadsOrBatch) {
  const std::vector<State> poses = Poses(24);
  CostBatch serial, parallel;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    Prepared(prediction())->Evaluate(poses, &serial);
  }
  auto lik = [&] {
    tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
    auto l = Prepared(prediction());
    l->Evaluate(poses, &parallel);
    return l;
  }();
  ASSERT_EQ(serial.total.size(), 24);
  EXPECT_EQ(serial.total, parallel.total);
  EXPECT_EQ(serial.link, parallel.link);
  if (lik->decomposable()) {
    EXPECT_EQ(serial.link.rows(), 24);
    EXPECT_EQ(serial.link.cols(), static_cast<int>(model_->links().size()));
  }
  // Alone, and in reverse order.
  std::vector<State> reversed(poses.rbegin(), poses.rend());
  CostBatch back;
  lik->Evaluate(reversed, &back);
  for (int j = 0; j < 24; ++j) {
    CostBatch one;
    lik->Evaluate({poses[j]}, &one);
    EXPECT_EQ(one.total[0], serial.total[j]) << "pose " << j;
    EXPECT_EQ(back.total[23 - j], serial.total[j]) << "pose " << j;
    if (lik->decomposable()) {
      EXPECT_EQ(one.link.row(0), serial.link.row(j)) << "pose " << j;
      EXPECT_EQ(back.link.row(23 - j), serial.link.row(j)) << "pose " << j;
    }
  }
}

// (b) The overall cost psi depends on the frame only; the prior X-bar shapes only the per-link
// costs (through the edge prior, Eq. 9).
TEST_P(LikelihoodConformance, OverallCostDoesNotDependOnThePrior) {
  if (!DecomposesByTheEdgePrior(GetParam())) GTEST_SKIP() << "learns from the first prior";
  State bad_prior = truth();
  bad_prior[0] += 150;
  bad_prior[model_->links()[model_->LinkIndex("left_upper_leg")].dof_offset + 1] += 0.6;
  const std::vector<State> poses = Poses(6);
  CostBatch a, b;
  Prepared(truth())->Evaluate(poses, &a);
  auto lik = Prepared(bad_prior);
  lik->Evaluate(poses, &b);
  EXPECT_EQ(a.total, b.total);
  if (lik->decomposable()) {
    EXPECT_NE(a.link, b.link);
  }
}

// (c) P(c|l) is a distribution over the cameras for every link (Eq. 5).
TEST_P(LikelihoodConformance, CameraWeightsSumToOneOverCameras) {
  if (!DecomposesByTheEdgePrior(GetParam())) GTEST_SKIP() << "no P(c|l)";
  auto lik = Prepared(prediction());
  ASSERT_TRUE(lik->decomposable());
  const int nc = static_cast<int>(seq_->cameras().size());
  const int num_links = static_cast<int>(model_->links().size());
  Eigen::MatrixXd pc(num_links, nc);
  for (int c = 0; c < nc; ++c) {
    const ObservationView v = lik->Observation(c);
    ASSERT_EQ(v.camera_weights.size(), num_links);
    pc.col(c) = v.camera_weights;
  }
  EXPECT_TRUE((pc.array() >= 0).all() && (pc.array() <= 1).all());
  for (int l = 0; l < num_links; ++l) EXPECT_NEAR(pc.row(l).sum(), 1.0, 1e-9) << "link " << l;
}

// (d) The true pose costs less than perturbed ones: overall, and for the perturbed link where
// the perturbation is that link's alone (the torso under a global shift or turn; a leg link
// bent at its own joint).
TEST_P(LikelihoodConformance, TruePoseCostsLessThanPerturbedPoses) {
  auto lik = Prepared(prediction());
  const auto& links = model_->links();
  std::vector<State> poses = {truth()};
  std::vector<int> perturbed_link = {-1};
  for (int d = 0; d < 3; ++d) {  // 40 mm shifts
    poses.push_back(truth());
    poses.back()[d] += 40;
    perturbed_link.push_back(0);
  }
  poses.push_back(truth());  // a 0.3 rad turn
  poses.back()[3] += 0.3;
  perturbed_link.push_back(0);
  for (const char* name :
       {"left_upper_leg", "right_upper_leg", "left_lower_leg", "right_lower_leg"}) {
    const int l = model_->LinkIndex(name);
    poses.push_back(truth());  // bent by 0.3 rad (the middle Euler angle of a 3-DOF joint)
    poses.back()[links[l].dof_offset + (links[l].dof_count == 3 ? 1 : 0)] += 0.3;
    model_->ReflectIntoLimits(&poses.back());
    perturbed_link.push_back(l);
  }
  CostBatch costs;
  lik->Evaluate(poses, &costs);
  for (size_t j = 1; j < poses.size(); ++j) {
    EXPECT_LT(costs.total[0], costs.total[j]) << "perturbation " << j;
    if (lik->decomposable()) {
      const int l = perturbed_link[j];
      EXPECT_LT(costs.link(0, l), costs.link(j, l)) << "perturbation " << j << ", link " << l;
    }
  }
}

// (e) Nothing of one frame leaks into the next: a likelihood that prepared and evaluated another
// frame (with another prior) first scores like a fresh one.
TEST_P(LikelihoodConformance, PreparingAnotherFrameFirstChangesNothing) {
  State off = prediction();
  off[1] += 300;
  auto used = Make();
  testing::Prepare(*used, *seq_, 0, *model_, off);
  CostBatch scratch;
  used->Evaluate(std::vector<State>(50, off), &scratch);
  testing::Prepare(*used, *seq_, 1, *model_, truth());
  CostBatch a, b;
  Prepared(truth())->Evaluate({truth(), off}, &a);
  used->Evaluate({truth(), off}, &b);
  EXPECT_EQ(a.total, b.total);
  EXPECT_EQ(a.link, b.link);
}

// The help's "key (default)" pairs are the defaults: each key set to the value the help names
// gives the same costs, overall and per link, as not setting it.
TEST_P(LikelihoodConformance, HelpMatchesTheDefaults) {
  const PluginRecord* record = registry_->Find("likelihood", GetParam());
  ASSERT_NE(record, nullptr);
  const std::vector<State> poses = Poses(6);
  CostBatch expected;
  Prepared(prediction())->Evaluate(poses, &expected);
  const std::regex pair(R"(([a-z_0-9]+) \(([^)]+)\))");
  int checked = 0;
  for (std::sregex_iterator it(record->options_help.begin(), record->options_help.end(), pair), end;
       it != end; ++it) {
    const std::string key = (*it)[1], text = (*it)[2];
    Json value = Json::parse(text, nullptr, false);
    if (value.is_discarded()) value = text;  // a bare word: a choice
    const Json options = {{key, value}};
    auto lik =
        registry_->CreateLikelihood(GetParam(), ConfigNode(options, "/likelihood/options"), "/t");
    testing::Prepare(*lik, *seq_, 1, *model_, prediction());
    CostBatch costs;
    lik->Evaluate(poses, &costs);
    EXPECT_EQ(costs.total, expected.total) << key << " = " << text << " is not the default";
    EXPECT_EQ(costs.link, expected.link) << key << " = " << text << " is not the default";
    ++checked;
  }
  EXPECT_GE(checked, 4) << "too few \"key (default)\" pairs in the help of " << GetParam();
}

// Options of the decomposition are refused without it, naming the key.
TEST_P(LikelihoodConformance, RefusesDecompositionOptionsWithoutDecomposing) {
  if (!DecomposesByTheEdgePrior(GetParam())) GTEST_SKIP() << "always decomposed";
  for (const Json& extra : {Json{{"temperature", 5}}, Json{{"camera_weights", "uniform"}}}) {
    Json options = {{"decompose", false}};
    options.update(extra);
    std::string error;
    try {
      registry_->CreateLikelihood(GetParam(), ConfigNode(options, "/likelihood/options"), "/t");
    } catch (const ConfigError& e) {
      error = e.what();
    }
    EXPECT_EQ(error, "/likelihood/options/" + extra.begin().key() +
                         ": applies only to the decomposition (decompose: true)");
    options["decompose"] = true;
    EXPECT_NO_THROW(
        registry_->CreateLikelihood(GetParam(), ConfigNode(options, "/likelihood/options"), "/t"));
  }
}

// Without the decomposition: the same overall cost, no per-link costs, no camera weights.
TEST_P(LikelihoodConformance, UndecomposedGivesTheSameOverallCost) {
  if (!DecomposesByTheEdgePrior(GetParam())) GTEST_SKIP() << "always decomposed";
  State off = truth();
  off[1] += 60;
  const Json undecomposed = {{"decompose", false}};
  auto a = Prepared(prediction());
  auto b = registry_->CreateLikelihood(GetParam(), ConfigNode(undecomposed, "/likelihood/options"),
                                       "/t");
  testing::Prepare(*b, *seq_, 1, *model_, prediction());
  EXPECT_TRUE(a->decomposable());
  EXPECT_FALSE(b->decomposable());
  CostBatch ca, cb;
  a->Evaluate({truth(), off}, &ca);
  b->Evaluate({truth(), off}, &cb);
  EXPECT_EQ(ca.total, cb.total);
  EXPECT_EQ(cb.link.cols(), 0);
  EXPECT_EQ(b->Observation(0).camera_weights.size(), 0);
}

INSTANTIATE_TEST_SUITE_P(AllLikelihoods, LikelihoodConformance,
                         ::testing::ValuesIn(LikelihoodPlugins()),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

}  // namespace
}  // namespace mocap
