// The tracking loop on a synthetic walk: a start that is deliberately wrong is recovered within a
// few frames, with the fixed first-layer spread and with the one that follows the motion; the
// recovery searches a costly frame again against the recent or the first frames.
#include <gtest/gtest.h>

#include <iostream>
#include <opencv2/core.hpp>

#include "mocap/metric.h"
#include "mocap/sequence.h"
#include "mocap/synth.h"
#include "mocap/tracker.h"
#include "test_util.h"

namespace mocap {
namespace {

using testing::ErrorOf;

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

// The recovery: a frame that costs clearly more than the reference frames is searched again. The
// reference is the recent frames, or (reference "first") the first frames, kept: a cost that
// climbs slowly stays near the recent median but leaves the first frames' behind.
TEST(Tracking, ACostlyFrameIsSearchedAgainAgainstTheChosenReference) {
  WalkFixture w;
  SequenceReader seq(w.dir);
  auto recovered_frames = [&](const Json& recovery, double degrade_per_frame) {
    const Json run = {
        {"model", {{"type", "cone_body"}}},
        {"likelihood", {{"type", "ocm"}}},
        {"search", {{{"type", "isa"}, {"options", {{"layers", 3}, {"particles", 20}}}}}},
        {"recovery", recovery}};
    Tracker tracker(*w.registry, run, Json::object(), 3);
    tracker.StartSequence(seq.cameras(), seq.Backgrounds());
    tracker.Start(seq.states()[0]);
    std::vector<int> out;
    for (int f = 0; f < seq.header().frame_count; ++f) {
      // From frame 3 on, more and more of the person is hidden behind a grey bar in every view:
      // the cost of any pose climbs a little each frame.
      std::vector<cv::Mat> images = seq.Images(f);
      if (f >= 3) {
        for (cv::Mat& img : images) {
          const int rows = std::min(img.rows, static_cast<int>((f - 2) * degrade_per_frame));
          img.rowRange(0, rows).setTo(cv::Scalar(128, 128, 128));
        }
      }
      if (tracker.Track(f, images).recovered) out.push_back(f);
    }
    return out;
  };
  const Json first = {{"cost_ratio", 1.1}, {"window", 3}, {"reference", "first"}};
  const Json recent = {{"cost_ratio", 1.1}, {"window", 3}};
  // Frames 0-2 are the reference; nothing is searched again while they are being collected.
  const std::vector<int> with_first = recovered_frames(first, 20);
  ASSERT_FALSE(with_first.empty());
  EXPECT_GE(with_first.front(), 3);
  // Against the first frames, the slowly hidden person keeps triggering; against the recent
  // ones, which climb with it, fewer frames do.
  const std::vector<int> with_recent = recovered_frames(recent, 20);
  // Watching each link's own cost as well sees at least as many frames here.
  Json per_link = first;
  per_link["per_link"] = true;
  const std::vector<int> with_links = recovered_frames(per_link, 20);
  std::cout << "frames searched again: " << with_first.size() << " against the first frames, "
            << with_recent.size() << " against the recent ones, " << with_links.size()
            << " against the first frames per link\n";
  EXPECT_GT(with_first.size(), with_recent.size());
  EXPECT_GE(with_links.size(), with_first.size());
  EXPECT_NE(ErrorOf([] {
              const Json bad = {{"reference", "median"}};
              ReadRecoveryOptions(ConfigNode(bad, "/recovery"));
            }).find("/recovery/reference"),
            std::string::npos);
}

}  // namespace
}  // namespace mocap
