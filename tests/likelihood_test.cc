// The OCM likelihood plugin on a real synthetic frame (rendered, background-subtracted).
#include "mocap/likelihood.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "mocap/body_model.h"
#include "mocap/sequence.h"
#include "mocap/skeleton.h"
#include "mocap/synth.h"
#include "test_util.h"

namespace mocap {
namespace {

class OcmOnSyntheticFrame : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    registry_ = testing::BuildTreeRegistry().release();
    const Json empty = Json::object();
    model_ = registry_->CreateModel("cone_body", ConfigNode(empty, "/m"), "/t");
    dir_ = new std::string(testing::SyntheticWalk("likelihood_walk", *model_));
  }
  static void TearDownTestSuite() {
    model_.reset();
    delete registry_;
    delete dir_;
  }

  std::shared_ptr<Likelihood> Make(const Json& options) {
    return registry_->CreateLikelihood("ocm", ConfigNode(options, "/likelihood/options"), "/t");
  }

  static std::string* dir_;
  static PluginRegistry* registry_;
  static std::shared_ptr<BodyModel> model_;
};
std::string* OcmOnSyntheticFrame::dir_ = nullptr;
PluginRegistry* OcmOnSyntheticFrame::registry_ = nullptr;
std::shared_ptr<BodyModel> OcmOnSyntheticFrame::model_;

TEST_F(OcmOnSyntheticFrame, TruePoseCostsLessThanPerturbedPoses) {
  SequenceReader seq(*dir_);
  const State truth = seq.states()[1];
  for (const char* edges : {"SA", "S"}) {
    auto lik = Make({{"edges", edges}});
    testing::Prepare(*lik, seq, 1, *model_, seq.states()[0]);
    std::vector<State> poses = {truth};
    const auto& links = model_->links();
    // Translations of 40 mm, a global turn, and each joint bent by 0.3 rad (the middle Euler
    // angle b of 3-DOF joints: twists of a near-symmetric cone about its own axis are
    // unobservable).
    for (int d = 0; d < 3; ++d) {
      poses.push_back(truth);
      poses.back()[d] += 40;
    }
    poses.push_back(truth);
    poses.back()[3] += 0.15;
    for (size_t l = 1; l < links.size(); ++l) {
      poses.push_back(truth);
      poses.back()[links[l].dof_offset + (links[l].dof_count == 3 ? 1 : 0)] += 0.3;
      model_->ReflectIntoLimits(&poses.back());
    }
    CostBatch costs;
    lik->Evaluate(poses, &costs);
    for (size_t j = 1; j < poses.size(); ++j) {
      EXPECT_LT(costs.total[0], costs.total[j]) << edges << " perturbation " << j;
    }
  }
}

TEST_F(OcmOnSyntheticFrame, MovingOneForearmChangesOnlyItsCost) {
  SequenceReader seq(*dir_);
  auto lik = Make(Json::object());
  testing::Prepare(*lik, seq, 0, *model_, seq.states()[0]);
  const State truth = seq.states()[0];
  State moved = truth;
  const int lla = model_->LinkIndex("left_lower_arm");
  moved[model_->links()[lla].dof_offset] += 0.5;
  CostBatch costs;
  lik->Evaluate({truth, moved}, &costs);
  ASSERT_EQ(costs.link.cols(), static_cast<int>(model_->links().size()));
  const double arm_change = std::fabs(costs.link(1, lla) - costs.link(0, lla));
  EXPECT_GT(arm_change, 0.02);
  for (const char* name :
       {"head", "left_upper_leg", "left_lower_leg", "right_upper_leg", "right_lower_leg"}) {
    const int l = model_->LinkIndex(name);
    // Not exactly zero: Eq. (6)'s observation->model term uses the whole model set, so a leg's
    // observation fragments that lie near the moved forearm see a (tiny-weighted) change.
    EXPECT_LT(std::fabs(costs.link(1, l) - costs.link(0, l)), 0.05 * arm_change) << name;
  }
}

// UpdatePrior relabels the prepared frame as PrepareFrame from that pose would, and leaves psi
// alone. Why a search wants it: labelled from a prediction whose forearm is elsewhere, the
// forearm's own cost favours the prediction's forearm more than when labelled from the truth.
TEST_F(OcmOnSyntheticFrame, UpdatingThePriorRelabelsAsPreparingFromThatPose) {
  SequenceReader seq(*dir_);
  const State truth = seq.states()[1];
  const int lla = model_->LinkIndex("left_lower_arm");
  State predicted = truth;
  predicted[model_->links()[lla].dof_offset] += 0.6;
  model_->ReflectIntoLimits(&predicted);
  const std::vector<State> poses = {truth, predicted};

  auto from_truth = Make(Json::object());
  testing::Prepare(*from_truth, seq, 1, *model_, truth);
  auto relabelled = Make(Json::object());
  testing::Prepare(*relabelled, seq, 1, *model_, predicted);
  CostBatch before, after, reference;
  relabelled->Evaluate(poses, &before);
  ASSERT_TRUE(relabelled->UpdatePrior(truth));
  relabelled->Evaluate(poses, &after);
  from_truth->Evaluate(poses, &reference);

  for (int j = 0; j < 2; ++j) {
    EXPECT_EQ(after.total[j], before.total[j]) << "psi does not depend on the prior";
    for (int l = 0; l < after.link.cols(); ++l) {
      EXPECT_NEAR(after.link(j, l), reference.link(j, l), 1e-12) << "pose " << j << " link " << l;
    }
  }
  for (int c = 0; c < static_cast<int>(seq.cameras().size()); ++c) {
    EXPECT_TRUE(relabelled->Observation(c).camera_weights.isApprox(
        from_truth->Observation(c).camera_weights, 1e-12));
  }
  const double margin_predicted = before.link(1, lla) - before.link(0, lla);
  const double margin_truth = reference.link(1, lla) - reference.link(0, lla);
  EXPECT_GT(margin_truth, margin_predicted + 0.01);

  // Without the decomposition there is nothing to relabel.
  auto plain = Make({{"decompose", false}});
  testing::Prepare(*plain, seq, 1, *model_, predicted);
  EXPECT_FALSE(plain->UpdatePrior(truth));
}

TEST_F(OcmOnSyntheticFrame, CameraWeightsSumToOneAndFollowVisibility) {
  SequenceReader seq(*dir_);
  auto lik = Make(Json::object());
  testing::Prepare(*lik, seq, 0, *model_, seq.states()[0]);
  const int nc = static_cast<int>(seq.cameras().size());
  Eigen::MatrixXd pc(model_->links().size(), nc);
  for (int c = 0; c < nc; ++c) {
    const ObservationView v = lik->Observation(c);
    ASSERT_EQ(v.camera_weights.size(), pc.rows());
    pc.col(c) = v.camera_weights;
    EXPECT_GT(v.fragments.size(), 200u);
    EXPECT_GT(cv::countNonZero(v.foreground), 2000);
  }
  for (int l = 0; l < pc.rows(); ++l) EXPECT_NEAR(pc.row(l).sum(), 1.0, 1e-9);
  // Uniform camera weights are the plain average.
  auto uniform = Make({{"camera_weights", "uniform"}});
  testing::Prepare(*uniform, seq, 0, *model_, seq.states()[0]);
  EXPECT_NEAR(uniform->Observation(0).camera_weights[0], 1.0 / nc, 1e-12);
}

}  // namespace
}  // namespace mocap
