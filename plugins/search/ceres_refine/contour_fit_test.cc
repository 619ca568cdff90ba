#include "contour_fit.h"

#include <gtest/gtest.h>

#include "mocap/metric.h"
#include "mocap/registry.h"
#include "mocap/search.h"
#include "mocap/sequence.h"
#include "test_util.h"

namespace mocap {
namespace {

// Frame 1 of a synthetic walk rendered from the cone body, prepared by ocm at the true pose.
class ContourFitOnSyntheticFrame : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    registry_ = testing::BuildTreeRegistry().release();
    const Json empty = Json::object();
    model_ = new std::shared_ptr<BodyModel>(
        registry_->CreateModel("cone_body", ConfigNode(empty, "/model/options"), "/t"));
    seq_ = new SequenceReader(testing::SyntheticWalk("contour_fit_walk", **model_));
    lik_ = new std::shared_ptr<Likelihood>(
        registry_->CreateLikelihood("ocm", ConfigNode(empty, "/likelihood/options"), "/t"));
    testing::Prepare(**lik_, *seq_, 1, **model_, seq_->states()[1]);
    observations_ = new std::vector<ObservationView>();
    for (int c = 0; c < static_cast<int>(seq_->cameras().size()); ++c) {
      observations_->push_back((*lik_)->Observation(c));
    }
  }
  static void TearDownTestSuite() {
    delete observations_;
    delete lik_;
    delete seq_;
    delete model_;
    delete registry_;
  }

  const BodyModel& model() const { return **model_; }
  const State& truth() const { return seq_->states()[1]; }
  std::vector<ContourFitView> Views() const {
    std::vector<ContourFitView> views;
    for (size_t c = 0; c < observations_->size(); ++c) {
      views.push_back({&seq_->cameras()[c], &(*observations_)[c].distance_transform,
                       &(*observations_)[c].fragments});
    }
    return views;
  }
  // The truth moved by `mm` on the root translation and `rad` on every angle, alternating in
  // sign, inside the limits.
  State Perturbed(double mm, double rad) const {
    State x = truth();
    for (int j = 0; j < x.size(); ++j) {
      const double sign = j % 2 == 0 ? 1.0 : -1.0;
      x[j] += sign * (model().dof_kinds()[j] == DofKind::kTranslation ? mm : rad);
      x[j] = std::clamp(x[j], model().lower_limits()[j], model().upper_limits()[j]);
    }
    return x;
  }
  double EndpointError(const State& x) const {
    return AbsoluteError(model().ComputeEndpoints(x), model().ComputeEndpoints(truth()));
  }

  static PluginRegistry* registry_;
  static std::shared_ptr<BodyModel>* model_;
  static SequenceReader* seq_;
  static std::shared_ptr<Likelihood>* lik_;
  static std::vector<ObservationView>* observations_;
};
PluginRegistry* ContourFitOnSyntheticFrame::registry_ = nullptr;
std::shared_ptr<BodyModel>* ContourFitOnSyntheticFrame::model_ = nullptr;
SequenceReader* ContourFitOnSyntheticFrame::seq_ = nullptr;
std::shared_ptr<Likelihood>* ContourFitOnSyntheticFrame::lik_ = nullptr;
std::vector<ObservationView>* ContourFitOnSyntheticFrame::observations_ = nullptr;

TEST_F(ContourFitOnSyntheticFrame, EveryViewHasATransformAndFragments) {
  for (const ObservationView& v : *observations_) {
    EXPECT_GT(v.distance_transform.width(), 0);
    EXPECT_GT(v.fragments.size(), 100u);
  }
}

// The analytic Jacobian (interpolant, robust function, chain rule) against central differences
// of the residuals themselves, column by column, at a pose off the truth.
TEST_F(ContourFitOnSyntheticFrame, DerivativesAgreeWithNumericDifferences) {
  ContourFit fit(model(), Views(), ContourFitOptions{});
  const State x = Perturbed(8.0, 0.03);
  fit.Linearize(x);
  const int n = fit.NumResiduals();
  const int d = static_cast<int>(x.size());
  ASSERT_GT(n, d + 200);
  std::vector<double> r(n), jac(static_cast<size_t>(n) * d);
  ASSERT_TRUE(fit.Evaluate(x.data(), r.data(), jac.data()));
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>
      analytic(jac.data(), n, d);
  int checked = 0;
  for (int j = 0; j < d; ++j) {
    const double h = model().dof_kinds()[j] == DofKind::kTranslation ? 0.5 : 1e-3;
    State xp = x, xm = x;
    xp[j] += h;
    xm[j] -= h;
    std::vector<double> rp(n), rm(n);
    ASSERT_TRUE(fit.Evaluate(xp.data(), rp.data(), nullptr));
    ASSERT_TRUE(fit.Evaluate(xm.data(), rm.data(), nullptr));
    Eigen::VectorXd numeric(n);
    for (int i = 0; i < n; ++i) numeric[i] = (rp[i] - rm[i]) / (2 * h);
    const double norm = analytic.col(j).norm();
    if (norm < 1e-9) continue;  // a coordinate that moves nothing visible (e.g. a hidden hand)
    EXPECT_LT((numeric - analytic.col(j)).norm(), 0.02 * norm) << "state coordinate " << j;
    // The gradient of E, what the solver follows, agrees closely too.
    const double g_numeric = 2 * numeric.dot(Eigen::Map<const Eigen::VectorXd>(r.data(), n));
    const double g = 2 * analytic.col(j).dot(Eigen::Map<const Eigen::VectorXd>(r.data(), n));
    EXPECT_NEAR(g_numeric, g, 0.02 * std::fabs(g) + 1e-6) << "state coordinate " << j;
    ++checked;
  }
  EXPECT_GE(checked, d - 4);
}

TEST_F(ContourFitOnSyntheticFrame, ReturnsCloserToTheTruthFromAPerturbedPose) {
  ContourFit fit(model(), Views(), ContourFitOptions{});
  const State start = Perturbed(25.0, 0.08);
  const ContourFitResult result = fit.Run(start);
  const double before = EndpointError(start), after = EndpointError(result.x);
  EXPECT_LT(result.final_cost, result.initial_cost);
  EXPECT_LT(after, 0.5 * before) << "endpoint error " << before << " -> " << after << " mm";
  EXPECT_GT(result.jacobian_evaluations, 0);
}

// The temporal term pulls towards its centre: heavily weighted, the fit stays near it; the same
// fit without it moves towards the truth.
TEST_F(ContourFitOnSyntheticFrame, TheTemporalTermHoldsTheFitNearItsCentre) {
  const State start = Perturbed(25.0, 0.08);
  ContourFitOptions held;
  held.temporal_weight = 1e4;
  ContourFit fit(model(), Views(), held);
  fit.SetTemporalCentre(start);
  const double moved = EndpointError(fit.Run(start).x) - EndpointError(start);
  EXPECT_LT(std::fabs(moved), 2.0) << "moved " << moved << " mm of endpoint error";
  ContourFit free_fit(model(), Views(), ContourFitOptions{});
  free_fit.SetTemporalCentre(start);  // no effect at weight 0
  EXPECT_LT(EndpointError(free_fit.Run(start).x), EndpointError(start) - 20.0);
}

// Per-coordinate factors on the temporal term (the plugin's temporal_fade): zero where the body
// moves frees those coordinates of the pull, and a factor of one everywhere is the plain term.
TEST_F(ContourFitOnSyntheticFrame, TemporalFactorsFreeTheCoordinatesThatMove) {
  const State start = Perturbed(25.0, 0.08);
  ContourFitOptions held;
  held.temporal_weight = 1e4;
  ContourFit faded(model(), Views(), held);
  faded.SetTemporalCentre(start, Eigen::VectorXd::Zero(start.size()));
  EXPECT_LT(EndpointError(faded.Run(start).x), EndpointError(start) - 20.0);
  ContourFit ones(model(), Views(), held), plain(model(), Views(), held);
  ones.SetTemporalCentre(start, Eigen::VectorXd::Ones(start.size()));
  plain.SetTemporalCentre(start);
  EXPECT_EQ(ones.Run(start).x, plain.Run(start).x);
}

// The heading is a full turn: a temporal centre written a turn away (as a heading that crossed
// +-pi is) is the same centre, not a pull of 2 pi; and the heading is not bounded at +-pi.
TEST_F(ContourFitOnSyntheticFrame, TheHeadingIsTakenModuloAFullTurn) {
  const int heading = 3;  // the root block: translation, then the Euler angles, heading first
  ASSERT_TRUE(model().FullTurn(heading));
  const State start = Perturbed(25.0, 0.08);
  ContourFitOptions held;
  held.temporal_weight = 1.0;
  State turned = truth();
  turned[heading] += 2 * M_PI;
  ContourFit near(model(), Views(), held), far(model(), Views(), held);
  near.SetTemporalCentre(truth());
  far.SetTemporalCentre(turned);
  const State a = near.Run(start).x, b = far.Run(start).x;
  EXPECT_LT((a - b).norm(), 1e-6);
  EXPECT_LT(EndpointError(b), EndpointError(start) - 20.0);
}

// The plugin: with ocm it takes the contour method, counts its own work and never returns a
// pose that psi scores worse than the start.
TEST_F(ContourFitOnSyntheticFrame, ThePluginRefinesThroughTheLikelihoodsTransforms) {
  auto stage = registry_->CreateSearch("ceres_refine", ConfigNode(Json::object(), "/o"), "/t");
  LikelihoodCapabilities caps;
  caps.per_link_costs = (*lik_)->decomposable();
  caps.links = static_cast<int>(model().links().size());
  caps.distance_transforms = (*lik_)->provides_distance_transforms();
  ASSERT_TRUE(caps.distance_transforms);
  stage->Configure(model(), caps);
  SearchContext ctx(model(), **lik_, 1);
  ctx.SetCameras(seq_->cameras());
  const State start = Perturbed(25.0, 0.08);
  const State x = stage->Run(start, ctx);
  EXPECT_GT(ctx.residual_evaluations(), 0);
  EXPECT_EQ(ctx.evaluations(), 2);  // the final comparison only
  CostBatch costs;
  (*lik_)->Evaluate({start, x}, &costs);
  EXPECT_LT(costs.total[1], costs.total[0]);
  EXPECT_LT(EndpointError(x), 0.5 * EndpointError(start));
}

// restarts: a forearm and upper arm swung 1 rad away are out of the local refinement's reach;
// a further start with that block moved back finds the truth, and psi picks it. The offsets are
// checked against the model.
TEST_F(ContourFitOnSyntheticFrame, ThePluginsRestartsReachALimbTheStartHasFarOff) {
  LikelihoodCapabilities caps;
  caps.per_link_costs = (*lik_)->decomposable();
  caps.links = static_cast<int>(model().links().size());
  caps.distance_transforms = (*lik_)->provides_distance_transforms();
  auto make = [&](const Json& options) {
    auto stage = registry_->CreateSearch("ceres_refine", ConfigNode(options, "/o"), "/t");
    stage->Configure(model(), caps);
    return stage;
  };
  const int arm = model().links()[model().LinkIndex("right_upper_arm")].dof_offset;
  State start = truth();
  start[arm + 1] += 1.0;  // swung forward
  model().ReflectIntoLimits(&start);
  auto run = [&](const Json& options, std::int64_t* evaluations) {
    auto stage = make(options);
    SearchContext ctx(model(), **lik_, 1);
    ctx.SetCameras(seq_->cameras());
    const State x = stage->Run(start, ctx);
    *evaluations = ctx.evaluations();
    EXPECT_EQ(*evaluations, stage->SamplesPerFrame());
    return x;
  };
  std::int64_t plain_evaluations = 0, restart_evaluations = 0;
  const State plain = run(Json::object(), &plain_evaluations);
  const State restarted =
      run({{"restarts", {{"right_upper_arm", {{0.0, -1.0, 0.0}, {0.0, 0.5, 0.0}}}}}},
          &restart_evaluations);
  EXPECT_EQ(plain_evaluations, 2);
  EXPECT_EQ(restart_evaluations, 4);  // start, the estimate's refinement and two restarts
  EXPECT_GT(EndpointError(plain), 40.0) << "the plain refinement reached the arm anyway";
  EXPECT_LT(EndpointError(restarted), 0.3 * EndpointError(plain));
  EXPECT_NEAR(restarted[arm + 1], truth()[arm + 1], 0.1);
  // Offsets are checked against the model's links and their blocks.
  auto message = [&](const Json& restarts) -> std::string {
    try {
      make({{"restarts", restarts}});
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message({{"tail", {{0.0}}}}).find("/o/restarts/tail"), std::string::npos);
  EXPECT_NE(message({{"head", {{0.1, 0.2}}}}).find("/o/restarts/head/0"), std::string::npos);
  EXPECT_NE(message({{"head", 3}}).find("list of offsets"), std::string::npos);
}

}  // namespace
}  // namespace mocap
