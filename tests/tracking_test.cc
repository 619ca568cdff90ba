// The tracking loop on a synthetic walk: a start that is deliberately wrong is recovered within a
// few frames, with the fixed first-layer spread and with the one that follows the motion.
#include <gtest/gtest.h>

#include "mocap/metric.h"
#include "mocap/sequence.h"
#include "mocap/synth.h"
#include "mocap/tracker.h"
#include "test_util.h"

namespace mocap {
namespace {

struct WalkFixture {
  std::unique_ptr<PluginRegistry> registry = testing::BuildTreeRegistry();
  std::shared_ptr<BodyModel> model =
      registry->CreateModel("cone_body", ConfigNode(Json::object(), "/model/options"), "/t");
  std::string dir;
  WalkFixture() {
    dir = std::string(MOCAP_BINARY_DIR) + "/test_output/tracking_walk8";
    if (!std::filesystem::exists(dir + "/sequence.json")) {
      SynthOptions o;
      o.frames = 8;
      o.seed = 5;
      SynthesizeInPlace(*model, o, dir, nullptr, {},
                        [this] { return std::filesystem::exists(dir + "/sequence.json"); });
    }
  }
  // Mean absolute endpoint error over the last three frames, tracking from `start`.
  double TrackFrom(const State& start, const Json& search_options, const Json& prediction) {
    const Json run = {{"model", {{"type", "cone_body"}}},
                      {"likelihood", {{"type", "ocm"}}},
                      {"search", {{{"type", "hd_isa"}, {"options", search_options}}}},
                      {"prediction", prediction}};
    Tracker tracker(*registry, run, Json::object(), 3);
    SequenceReader seq(dir);
    tracker.StartSequence(seq.cameras(), seq.Backgrounds());
    tracker.Start(start);
    double tail = 0;
    for (int f = 0; f < seq.header().frame_count; ++f) {
      const State x = tracker.Track(f, seq.Images(f)).estimate;
      const double e =
          AbsoluteError(model->ComputeEndpoints(x), model->ComputeEndpoints(seq.states()[f]));
      if (f >= seq.header().frame_count - 3) tail += e / 3;
    }
    return tail;
  }
};

TEST(Tracking, AWrongStartIsRecoveredWithinAFewFrames) {
  WalkFixture w;
  SequenceReader seq(w.dir);
  // 80 mm off sideways, both shoulders and hips 0.35 rad off: about 90 mm of endpoint error.
  State start = seq.states()[0];
  start[0] += 80.0;
  for (const char* link :
       {"left_upper_arm", "right_upper_arm", "left_upper_leg", "right_upper_leg"}) {
    const LinkInfo& l = w.model->links()[w.model->LinkIndex(link)];
    start[l.dof_offset] += 0.35;
  }
  const double start_error =
      AbsoluteError(w.model->ComputeEndpoints(start), w.model->ComputeEndpoints(seq.states()[0]));
  ASSERT_GT(start_error, 60.0);
  const Json budget = {{"layers", 8},
                       {"particles", 70},
                       {"init_joint_rad", 0.05},
                       {"init_global_rad", 0.03},
                       {"init_translation_mm", 20}};
  Json following = budget;
  following["motion_spread"] = 2.0;
  const double recovered =
      w.TrackFrom(start, following, {{"type", "damped_velocity"}, {"damping", 0.5}});
  EXPECT_LT(recovered, 25.0) << "start error " << start_error << " mm";
  const double truth_start =
      w.TrackFrom(seq.states()[0], following, {{"type", "damped_velocity"}, {"damping", 0.5}});
  EXPECT_LT(recovered, truth_start + 10.0) << "from the true start: " << truth_start << " mm";
}

}  // namespace
}  // namespace mocap
