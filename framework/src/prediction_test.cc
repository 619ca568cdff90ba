#include "mocap/prediction.h"

#include <gtest/gtest.h>

#include "mocap/skeleton.h"

namespace mocap {
namespace {

std::unique_ptr<Prediction> Make(const Json& block) {
  return CreatePrediction(ConfigNode(block, "/prediction"));
}

// The message of the error a block raises, empty if none.
std::string ErrorOf(const Json& block) {
  try {
    Make(block);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

// Two frames tracked, 10 mm and 0.02 rad of motion per frame on every coordinate.
struct History {
  KinematicSkeleton model{BodyDimensions{}};
  State x0 = model.DefaultPose(), x1 = x0;
  History() {
    for (int d = 0; d < x1.size(); ++d) {
      x1[d] += model.dof_kinds()[d] == DofKind::kTranslation ? 10.0 : 0.02;
    }
  }
  State PredictAfterBoth(const Json& block) const {
    auto p = Make(block);
    p->Reset(x0);
    p->Update(x1);
    return p->Predict(model);
  }
};

TEST(Prediction, EachTypeExtrapolatesByItsOwnFactor) {
  History h;
  const State step = h.x1 - h.x0;
  EXPECT_TRUE(h.PredictAfterBoth({{"type", "constant_position"}}).isApprox(h.x1));
  EXPECT_TRUE(h.PredictAfterBoth({{"type", "constant_velocity"}}).isApprox(h.x1 + step));
  EXPECT_TRUE(h.PredictAfterBoth({{"type", "damped_velocity"}}).isApprox(h.x1 + 0.5 * step));
  EXPECT_TRUE(h.PredictAfterBoth({{"type", "damped_velocity"}, {"damping", 0.25}})
                  .isApprox(h.x1 + 0.25 * step));
  // Undamped, it is constant velocity bit for bit.
  EXPECT_EQ(h.PredictAfterBoth({{"type", "damped_velocity"}, {"damping", 1.0}}),
            h.PredictAfterBoth({{"type", "constant_velocity"}}));
}

// "links": only the listed links' blocks are extrapolated, every other block stays put.
TEST(Prediction, TheListedLinksAloneMoveOn) {
  History h;
  const State x = h.PredictAfterBoth({{"type", "constant_velocity"}, {"links", {"torso"}}});
  const State all = h.PredictAfterBoth({{"type", "constant_velocity"}});
  const LinkInfo& torso = h.model.links()[kTorso];
  EXPECT_TRUE(x.head(torso.dof_count).isApprox(all.head(torso.dof_count)));
  EXPECT_FALSE(x.head(torso.dof_count).isApprox(h.x1.head(torso.dof_count)));
  const int rest = static_cast<int>(x.size()) - torso.dof_count;
  EXPECT_EQ(x.tail(rest),  // the limbs: where they were
            h.PredictAfterBoth({{"type", "constant_position"}}).tail(rest));
  // A name the model does not have is an error naming the entry: at once with the model, else at
  // the first prediction.
  const Json bad = {{"type", "damped_velocity"}, {"links", {"torso", "tail"}}};
  EXPECT_THROW(CreatePrediction(ConfigNode(bad, "/prediction"), &h.model), ConfigError);
  auto p = Make(bad);
  p->Reset(h.x0);
  try {
    p->Predict(h.model);
    ADD_FAILURE() << "no error for a link the model lacks";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/prediction/links/1"), std::string::npos) << e.what();
  }
}

// A heading that crossed +-pi moved the short way round: the prediction carries on from there
// instead of turning the body round (0.06 rad a frame, not 2 pi - 0.06).
TEST(Prediction, AHeadingThatCrossedPiCarriesOn) {
  History h;
  const int heading = 3;
  ASSERT_TRUE(h.model.FullTurn(heading));
  for (const double damping : {0.5, 1.0}) {
    auto p = Make({{"type", "damped_velocity"}, {"damping", damping}});
    State before = h.x0, last = h.x0;
    before[heading] = M_PI - 0.03;
    last[heading] = -M_PI + 0.03;
    p->Reset(before);
    p->Update(last);
    const double predicted = p->Predict(h.model)[heading];
    EXPECT_NEAR(std::remainder(predicted - (last[heading] + damping * 0.06), 2 * M_PI), 0.0, 1e-9)
        << "damping " << damping << ": " << predicted;
  }
}

TEST(Prediction, AfterResetTheFirstPredictionIsTheStart) {
  History h;
  auto p = Make({{"type", "damped_velocity"}});
  p->Reset(h.x1);
  EXPECT_TRUE(p->Predict(h.model).isApprox(h.x1));
}

TEST(Prediction, OptionsAreCheckedWithTheirPath) {
  EXPECT_NE(ErrorOf({{"type", "constant_velocity"}, {"damping", 0.5}}).find("/prediction/damping"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"type", "damped_velocity"}, {"damping", 1.5}}).find("/prediction/damping"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"type", "kalman"}}).find("/prediction/type"), std::string::npos);
  EXPECT_NE(
      ErrorOf({{"type", "constant_position"}, {"links", {"torso"}}}).find("/prediction/links"),
      std::string::npos);
  EXPECT_NE(
      ErrorOf({{"type", "constant_velocity"}, {"links", Json::array()}}).find("/prediction/links"),
      std::string::npos);
}

// "mixture": its prediction is the first component's, its hypotheses every component's, and each
// component learns from the same estimates.
TEST(Prediction, AMixtureOffersEachComponentsPrediction) {
  History h;
  const Json position = {{"type", "constant_position"}}, velocity = {{"type", "constant_velocity"}};
  auto p = Make({{"type", "mixture"}, {"of", {position, velocity}}});
  p->Reset(h.x0);
  p->Update(h.x1);
  EXPECT_EQ(p->Predict(h.model), h.PredictAfterBoth(position));
  const std::vector<State> both = p->Hypotheses(h.model);
  ASSERT_EQ(both.size(), 2u);
  EXPECT_EQ(both[0], h.PredictAfterBoth(position));
  EXPECT_EQ(both[1], h.PredictAfterBoth(velocity));
  // A single model's one hypothesis is its prediction.
  auto single = Make(velocity);
  single->Reset(h.x0);
  single->Update(h.x1);
  ASSERT_EQ(single->Hypotheses(h.model).size(), 1u);
  EXPECT_EQ(single->Hypotheses(h.model)[0], both[1]);
}

TEST(Prediction, AMixturesComponentsAreCheckedWithTheirPath) {
  const Json position = {{"type", "constant_position"}};
  EXPECT_NE(ErrorOf({{"type", "mixture"}}).find("/prediction/of: must be a list"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"type", "mixture"}, {"of", {position}}}).find("/prediction/of"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"type", "mixture"},
                     {"of", {position, {{"type", "damped_velocity"}, {"damping", 2}}}}})
                .find("/prediction/of/1/damping"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"type", "mixture"}, {"of", {position, {{"type", "mixture"}}}}})
                .find("/prediction/of/1/type"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"type", "mixture"}, {"of", {position, position}}, {"damping", 0.5}})
                .find("/prediction/damping"),
            std::string::npos);
}

}  // namespace
}  // namespace mocap
