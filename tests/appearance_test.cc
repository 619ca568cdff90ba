// The appearance likelihood: each link's colours learned on the first frame, against the image
// colours under its surface points.
#include <gtest/gtest.h>

#include "mocap/registry.h"
#include "mocap/sequence.h"
#include "test_util.h"

namespace mocap {
namespace {

struct AppearanceFrame {
  std::unique_ptr<PluginRegistry> registry = testing::BuildTreeRegistry();
  std::shared_ptr<BodyModel> model;
  std::unique_ptr<SequenceReader> seq;
  std::shared_ptr<Likelihood> lik;
  explicit AppearanceFrame(const Json& options = Json::object()) {
    model = registry->CreateModel("cone_body", ConfigNode(Json::object(), "/model/options"), "/t");
    seq = std::make_unique<SequenceReader>(testing::SyntheticWalk("appearance_walk", *model));
    lik =
        registry->CreateLikelihood("appearance", ConfigNode(options, "/likelihood/options"), "/t");
  }
};

// Learned from the truth of frame 0, the truth of frame 1 costs less than the same pose with the
// right arm swung across the body, overall and in the bare forearm's own cost (the sleeve over
// the shirt is the shirt's colour and may cost as little), while a link that did not move keeps
// its cost: the decomposition is by construction.
TEST(Appearance, TheTrueArmCostsLessThanAnArmOverTheShirt) {
  AppearanceFrame f;
  SequenceInput sequence;
  sequence.cameras = f.seq->cameras();
  sequence.backgrounds = f.seq->Backgrounds();
  f.lik->PrepareSequence(sequence, *f.model);
  FrameInput first{0, f.seq->Images(0)};
  f.lik->PrepareFrame(first, f.seq->states()[0]);  // learns the palettes
  FrameInput second{1, f.seq->Images(1)};
  const State truth = f.seq->states()[1];
  f.lik->PrepareFrame(second, truth);
  ASSERT_TRUE(f.lik->decomposable());

  const int arm = f.model->LinkIndex("right_upper_arm");
  const int forearm = f.model->LinkIndex("right_lower_arm");
  const int leg = f.model->LinkIndex("left_upper_leg");
  State swung = truth;
  swung[f.model->links()[arm].dof_offset] += 0.9;  // across the chest
  f.model->ReflectIntoLimits(&swung);
  CostBatch costs;
  f.lik->Evaluate({truth, swung}, &costs);
  std::cout << "truth " << costs.total[0] << " swung " << costs.total[1] << "; forearm "
            << costs.link(0, forearm) << " / " << costs.link(1, forearm) << "; upper arm "
            << costs.link(0, arm) << " / " << costs.link(1, arm) << "\n";
  EXPECT_LT(costs.total[0], costs.total[1]);
  EXPECT_LT(costs.link(0, forearm) + 0.1, costs.link(1, forearm));
  EXPECT_NEAR(costs.link(0, leg), costs.link(1, leg), 0.02);
}

TEST(Appearance, OptionsAreCheckedWithTheirPath) {
  auto error = [](const Json& options) {
    return testing::ErrorOf([&] { AppearanceFrame f(options); });
  };
  EXPECT_EQ(error({{"colours", 0}}).rfind("/likelihood/options/colours", 0), 0u);
  EXPECT_EQ(error({{"facing", 1.5}}).rfind("/likelihood/options/facing", 0), 0u);
  EXPECT_EQ(error({{"temperature", 15}}).rfind("/likelihood/options/temperature", 0), 0u)
      << "no edge prior, no temperature";
  EXPECT_EQ(error({{"colours", 3}, {"chroma_sigma", 10}}), "");
}

}  // namespace
}  // namespace mocap
