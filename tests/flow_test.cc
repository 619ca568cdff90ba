// The flow search stage: the previous estimate carried by the images' optical flow, through the
// tracker, which hands each frame's stages the previous frame's images and estimate.
#include <gtest/gtest.h>

#include "mocap/metric.h"
#include "mocap/sequence.h"
#include "mocap/synth.h"
#include "mocap/tracker.h"
#include "test_util.h"

namespace mocap {
namespace {

struct FastBoxing {
  std::unique_ptr<PluginRegistry> registry = testing::BuildTreeRegistry();
  std::shared_ptr<BodyModel> model =
      registry->CreateModel("cone_body", ConfigNode(Json::object(), "/model/options"), "/t");
  std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_output/flow_boxing20hz";
  FastBoxing() {
    if (!std::filesystem::exists(dir + "/sequence.json")) {
      // Boxing at 20 frames a second: three times the displacement per frame of 60 Hz.
      SynthOptions o;
      o.frames = 3;
      o.fps = 20;
      o.motion = "boxing";
      o.seed = 7;
      SynthesizeInPlace(*model, o, dir, nullptr, {},
                        [this] { return std::filesystem::exists(dir + "/sequence.json"); });
    }
  }
  double Error(const State& a, const State& b) const {
    return AbsoluteError(model->ComputeEndpoints(a), model->ComputeEndpoints(b));
  }
  Json Run(const Json& flow_options) const {
    return {{"model", {{"type", "cone_body"}}},
            {"likelihood", {{"type", "ocm"}}},
            {"search", {{{"type", "flow"}, {"options", flow_options}}}},
            {"prediction", {{"type", "constant_position"}}}};
  }
};

// From the true pose of frame 0, the stage alone (no likelihood evaluation) moves the estimate
// of frames 1 and 2 most of the way to their truth; without a previous frame it changes nothing.
TEST(FlowStage, CarriesThePreviousEstimateWithTheImages) {
  FastBoxing b;
  SequenceReader seq(b.dir);
  Tracker tracker(*b.registry, b.Run(Json::object()), Json::object(), 3);
  EXPECT_EQ(tracker.samples_per_frame(), 0);
  tracker.StartSequence(seq.cameras(), seq.Backgrounds());
  tracker.Start(seq.states()[0]);
  const FrameEstimate first = tracker.Track(0, seq.Images(0));
  EXPECT_LT((first.estimate - seq.states()[0]).norm(), 1e-9);  // nothing to follow yet
  EXPECT_EQ(first.residual_evaluations, 0);
  for (int f = 1; f <= 2; ++f) {
    const double still = b.Error(seq.states()[f - 1], seq.states()[f]);
    const FrameEstimate e = tracker.Track(f, seq.Images(f));
    const double followed = b.Error(e.estimate, seq.states()[f]);
    std::cout << "frame " << f << ": the previous pose is " << still << " mm off, the flow's "
              << followed << " mm\n";
    EXPECT_GT(still, 25.0) << "the motion is too slow to test anything";
    EXPECT_LT(followed, (f == 1 ? 0.5 : 0.75) * still);
    EXPECT_EQ(e.evaluations, 0);
    EXPECT_GT(e.residual_evaluations, 0);
  }
}

// Tracker::Start forgets the previous images: the first frame after it is not followed from a
// frame of another start.
TEST(FlowStage, AStartForgetsThePreviousFrame) {
  FastBoxing b;
  SequenceReader seq(b.dir);
  Tracker tracker(*b.registry, b.Run(Json::object()), Json::object(), 3);
  tracker.StartSequence(seq.cameras(), seq.Backgrounds());
  tracker.Start(seq.states()[0]);
  tracker.Track(0, seq.Images(0));
  tracker.Start(seq.states()[2]);
  const FrameEstimate e = tracker.Track(2, seq.Images(2));
  EXPECT_EQ(e.residual_evaluations, 0);  // the stage had nothing to follow
  EXPECT_LT((e.estimate - seq.states()[2]).norm(), 1e-9);
}

// The flow's link support gates limb_scan (lost_below): a chain is scanned only when the flow
// followed less than that share of one of its links' points. Not on the first frame (nothing
// measured), not on the same images again (nothing moved, everything followed); on boxing at
// 20 Hz the arms' points are not all followed, and with lost_below 1 their chains are scanned.
TEST(FlowStage, LimbScanSearchesOnlyWhatTheFlowLost) {
  FastBoxing b;
  SequenceReader seq(b.dir);
  // The residual evaluations of frame 0, frame 0 again, then frame 1.
  auto run = [&](double lost_below) {
    Json config = b.Run(Json::object());
    if (lost_below > 0) {
      config["search"].push_back(
          {{"type", "limb_scan"}, {"options", {{"lost_below", lost_below}}}});
    }
    Tracker tracker(*b.registry, config, Json::object(), 3);
    tracker.StartSequence(seq.cameras(), seq.Backgrounds());
    tracker.Start(seq.states()[0]);
    std::vector<std::int64_t> work;
    for (const int f : {0, 0, 1})
      work.push_back(tracker.Track(f, seq.Images(f)).residual_evaluations);
    return work;
  };
  const std::vector<std::int64_t> flow = run(0), half = run(0.5), all = run(1.0);
  EXPECT_EQ(flow[0], 0);
  EXPECT_EQ(half[0], 0) << "nothing measured on the first frame: nothing scanned";
  EXPECT_GT(flow[1], 0);
  EXPECT_EQ(half[1], flow[1]) << "nothing moved, nothing lost, nothing scanned";
  EXPECT_GT(all[2], flow[2] + 1000) << "the arms' support is below 1 at 20 Hz: scanned";
}

TEST(FlowStage, OptionsAreCheckedWithTheirPath) {
  FastBoxing b;
  auto error = [&](const Json& options) -> std::string {
    try {
      Tracker tracker(*b.registry, b.Run(options), Json::object(), 3);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(error({{"preset", "slow"}}).find("/search/0/options/preset"), std::string::npos);
  EXPECT_NE(error({{"fb_px", -1}}).find("/search/0/options/fb_px"), std::string::npos);
  EXPECT_NE(error({{"flow", 1}}).find("/search/0/options/flow"), std::string::npos);
  EXPECT_NE(error({{"support_points", 0}}).find("/search/0/options/support_points"),
            std::string::npos);
  EXPECT_EQ(error({{"preset", "fast"}, {"as_prediction", false}}), "");
}

}  // namespace
}  // namespace mocap
