// The silhouette likelihood plugin on a real synthetic frame (rendered, background-subtracted).
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/core.hpp>

#include "mocap/body_model.h"
#include "mocap/likelihood.h"
#include "mocap/sequence.h"
#include "mocap/skeleton.h"
#include "mocap/synth.h"
#include "test_util.h"

namespace mocap {
namespace {

class SilhouetteOnSyntheticFrame : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    registry_ = testing::BuildTreeRegistry().release();
    const Json empty = Json::object();
    model_ = registry_->CreateModel("cone_body", ConfigNode(empty, "/m"), "/t");
    dir_ = new std::string(testing::SyntheticWalk("silhouette_walk", *model_));
  }
  static void TearDownTestSuite() {
    model_.reset();
    delete registry_;
    delete dir_;
  }

  std::shared_ptr<Likelihood> Make(const Json& options) {
    return registry_->CreateLikelihood("silhouette", ConfigNode(options, "/likelihood/options"),
                                       "/t");
  }
  // The error message of constructing with `options`, "" when it constructs.
  std::string ErrorOf(const Json& options) {
    try {
      Make(options);
    } catch (const std::exception& e) {
      return e.what();
    }
    return "";
  }

  static std::string* dir_;
  static PluginRegistry* registry_;
  static std::shared_ptr<BodyModel> model_;
};
std::string* SilhouetteOnSyntheticFrame::dir_ = nullptr;
PluginRegistry* SilhouetteOnSyntheticFrame::registry_ = nullptr;
std::shared_ptr<BodyModel> SilhouetteOnSyntheticFrame::model_;

TEST_F(SilhouetteOnSyntheticFrame, TruePoseCostsLessThanPerturbedPoses) {
  SequenceReader seq(*dir_);
  const State truth = seq.states()[1];
  for (int scale_down : {4, 2}) {
    auto lik = Make({{"scale_down", scale_down}});
    testing::Prepare(*lik, seq, 1, *model_, seq.states()[0]);
    std::vector<State> poses = {truth};
    const auto& links = model_->links();
    // Translations of 40 mm, a global turn, and each joint bent by 0.3 rad (the middle Euler
    // angle b of 3-DOF joints: twists of a near-symmetric cone about its own axis are
    // unobservable in a silhouette as well).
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
    // The model explains the observed silhouette up to the foreground extraction's errors.
    EXPECT_LT(costs.total[0], 0.2) << "scale_down " << scale_down;
    for (size_t j = 1; j < poses.size(); ++j) {
      EXPECT_LT(costs.total[0], costs.total[j])
          << "scale_down " << scale_down << " perturbation " << j;
    }
  }
}

TEST_F(SilhouetteOnSyntheticFrame, MovingOneForearmChangesOnlyItsCost) {
  SequenceReader seq(*dir_);
  // At the default threshold (30) the skin-coloured left forearm is all but missing from the
  // foreground against the floor in three of the four views of this frame (331 of its 350
  // pixels in C1), so its cost hardly reacts and F's holes make the numbers noisy; the property
  // under test is the decomposition, so the forearm is made observable.
  auto lik = Make({{"foreground_threshold", 20}});
  testing::Prepare(*lik, seq, 0, *model_, seq.states()[0]);
  const State truth = seq.states()[0];
  State moved = truth;
  const int lla = model_->LinkIndex("left_lower_arm");
  moved[model_->links()[lla].dof_offset] += 0.5;
  CostBatch costs;
  lik->Evaluate({truth, moved}, &costs);
  ASSERT_EQ(costs.link.cols(), static_cast<int>(model_->links().size()));
  EXPECT_GT(costs.total[1], costs.total[0]);
  const double arm_change = costs.link(1, lla) - costs.link(0, lla);
  EXPECT_GT(arm_change, 0.1);
  for (const char* name :
       {"head", "left_upper_leg", "left_lower_leg", "right_upper_leg", "right_lower_leg"}) {
    const int l = model_->LinkIndex(name);
    // Not exactly zero: the pixels the forearm uncovers along the thigh carry some P(leg|p), and
    // the forearm changes which thigh pixels are visible (M_l is the visible part of link l).
    EXPECT_LT(std::fabs(costs.link(1, l) - costs.link(0, l)), 0.05 * arm_change) << name;
  }
}

TEST_F(SilhouetteOnSyntheticFrame, CameraWeightsSumToOneAndFollowVisibility) {
  SequenceReader seq(*dir_);
  auto lik = Make(Json::object());
  testing::Prepare(*lik, seq, 0, *model_, seq.states()[0]);
  const int nc = static_cast<int>(seq.cameras().size());
  const int num_links = static_cast<int>(model_->links().size());
  Eigen::MatrixXd pc(num_links, nc);
  for (int c = 0; c < nc; ++c) {
    const ObservationView v = lik->Observation(c);
    ASSERT_EQ(v.camera_weights.size(), pc.rows());
    pc.col(c) = v.camera_weights;
    EXPECT_EQ(v.foreground.rows, seq.cameras()[c].height);
    EXPECT_EQ(v.foreground.cols, seq.cameras()[c].width);
    EXPECT_GT(cv::countNonZero(v.foreground), 2000);
    // The silhouette boundary, every fragment on a foreground pixel and labelled.
    EXPECT_GT(v.fragments.size(), 200u);
    for (const Fragment& f : v.fragments) {
      ASSERT_GT(v.foreground.at<uint8_t>(static_cast<int>(f.y), static_cast<int>(f.x)), 0);
      ASSERT_GE(f.link, 0);
      ASSERT_LT(f.link, num_links);
    }
  }
  EXPECT_TRUE((pc.array() > 0).all());
  for (int l = 0; l < pc.rows(); ++l) EXPECT_NEAR(pc.row(l).sum(), 1.0, 1e-9);
  // Uniform camera weights are the plain average.
  auto uniform = Make({{"camera_weights", "uniform"}});
  testing::Prepare(*uniform, seq, 0, *model_, seq.states()[0]);
  EXPECT_NEAR(uniform->Observation(0).camera_weights[0], 1.0 / nc, 1e-12);
}

TEST_F(SilhouetteOnSyntheticFrame, BadOptionsNameTheirJsonPointer) {
  EXPECT_EQ(ErrorOf({{"scale_down", 0}}).rfind("/likelihood/options/scale_down", 0), 0u)
      << ErrorOf({{"scale_down", 0}});
  EXPECT_EQ(ErrorOf({{"temperature", -1.0}}).rfind("/likelihood/options/temperature", 0), 0u);
  EXPECT_EQ(ErrorOf({{"camera_weights", "best"}}).rfind("/likelihood/options/camera_weights", 0),
            0u);
  EXPECT_EQ(ErrorOf({{"decompose", "yes"}}).rfind("/likelihood/options/decompose", 0), 0u);
  EXPECT_EQ(ErrorOf({{"sigma_px", 10}}).rfind("/likelihood/options/sigma_px", 0), 0u)
      << ErrorOf({{"sigma_px", 10}});
  EXPECT_EQ(ErrorOf({{"scale_down", 2}, {"temperature", 5}, {"foreground_threshold", 20}}), "");
}

}  // namespace
}  // namespace mocap
