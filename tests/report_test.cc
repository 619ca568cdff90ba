// `mocap report`'s diagnosis (issue 12) on a results folder written by hand, with known costs
// and errors: the failure shares, lost-track events and per-joint means are the hand-computed
// ones; old results without per-joint errors still report; the pictures decode.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "mocap/config.h"
#include "mocap/io.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";

Json RunSummary(const std::string& name, const std::string& sequence, const std::string& config) {
  return {{"name", name},
          {"sequence", sequence},
          {"config", config},
          {"search", Json::array({"isa"})},
          {"samples_per_frame", 100},
          {"seconds_per_frame", 0.5},
          {"error_mm", {{"mean", 50.0}, {"std", 1.0}, {"max", 60.0}}},
          {"relative_error_mm", {{"mean", 40.0}, {"std", 1.0}, {"max", 50.0}}}};
}

// One frames.jsonl line; a NaN cost leaves the costs out (states that do not fit the model).
Json Frame(int f, double err, double cost_estimate, double cost_truth) {
  Json j = {{"frame", f}, {"error_mm", err}, {"relative_error_mm", err}, {"pose", {0.0}}};
  if (!std::isnan(cost_estimate)) {
    j["cost_estimate"] = cost_estimate;
    j["cost_truth"] = cost_truth;
  }
  return j;
}

void WriteFrames(const std::string& dir, const std::vector<Json>& frames) {
  std::string text = Json{{"mocap_version", "test"}}.dump() + "\n";
  for (const Json& f : frames) text += f.dump() + "\n";
  fs::create_directories(dir);
  WriteFileAtomic(dir + "/frames.jsonl", text);
}

// jump/A: two runs with per-joint errors; jump/B: an old run without them; walk/A: a run whose
// frames.jsonl is gone.
std::string HandMadeResults(const std::string& name) {
  const std::string out = testing::FreshDir(name);
  const double kNoCost = std::nan("");
  // Run a1: search fails at frames 0 and 4 (truth cheaper); the likelihood at 1, 2 (equal
  // costs) and 5 (> 50 mm); frame 3 is 40 mm off, no failure. Above 150 mm: 1-2 and 4.
  std::vector<Json> a1 = {Frame(0, 10, 1.0, 0.5), Frame(1, 160, 1.0, 2.0), Frame(2, 170, 1.0, 1.0),
                          Frame(3, 40, 1.0, 2.0), Frame(4, 200, 2.0, 1.0), Frame(5, 60, 1.0, 3.0)};
  for (int f = 0; f < 6; ++f) {
    a1[f]["joint_error_mm"] = {{"thorax", a1[f]["error_mm"]},
                               {"left_knee", 2.0 * f},
                               {"head", f == 0 ? Json(nullptr) : Json(30.0)}};
  }
  WriteFrames(out + "/a1", a1);
  // Run a2: no costs, four frames at 155 mm (one lost-track event of 4 frames).
  std::vector<Json> a2;
  for (int f = 0; f < 4; ++f) {
    a2.push_back(Frame(f, 155, kNoCost, kNoCost));
    a2.back()["joint_error_mm"] = {{"thorax", 100.0}, {"left_knee", 0.0}, {"head", 30.0}};
  }
  WriteFrames(out + "/a2", a2);
  // Run b: written before the per-joint errors existed.
  WriteFrames(out + "/b", {Frame(0, 20, 1.0, 2.0), Frame(1, 30, 1.0, 2.0)});
  const Json runs =
      Json::array({RunSummary("a1", "data/jump", "A"), RunSummary("a2", "data/jump", "A"),
                   RunSummary("b", "data/jump", "B"), RunSummary("gone", "data/walk", "A")});
  WriteFileAtomic(out + "/summary.json", Json{{"experiment", "hand"}, {"runs", runs}}.dump());
  return out;
}

const Json& GroupOf(const Json& report, const std::string& seq, const std::string& config) {
  for (const Json& g : report["groups"]) {
    if (g["sequence"] == seq && g["config"] == config) return g;
  }
  static const Json kNone;
  ADD_FAILURE() << "no group " << seq << "/" << config << " in " << report.dump();
  return kNone;
}

TEST(ReportDiagnosis, SharesLostTrackAndJointMeansAreTheHandComputedOnes) {
  const std::string out = HandMadeResults("report_diagnosis");
  ASSERT_EQ(testing::Shell(kMocap + " report " + out, out + "/../report_diagnosis.log"), 0)
      << ReadFile(out + "/../report_diagnosis.log");
  const std::string printed = ReadFile(out + "/../report_diagnosis.log");
  EXPECT_NE(printed.find("Diagnosis"), std::string::npos) << printed;
  EXPECT_NE(printed.find("Mean error per joint"), std::string::npos) << printed;

  const Json report = Json::parse(ReadFile(out + "/report.json"));
  ASSERT_EQ(report["joints"].size(), 15u);
  EXPECT_EQ(report["joints"][0], "thorax");
  const Json& a = GroupOf(report, "jump", "A");
  EXPECT_EQ(a["runs"], 2);
  EXPECT_EQ(a["frames"], 10);
  EXPECT_EQ(a["frames_with_costs"], 6);  // a2 has no costs
  EXPECT_EQ(a["search_failed_frames"], 2);
  EXPECT_DOUBLE_EQ(a["search_failed_share"].get<double>(), 2.0 / 6);
  EXPECT_EQ(a["likelihood_failed_frames"], 3);
  EXPECT_DOUBLE_EQ(a["likelihood_failed_share"].get<double>(), 3.0 / 6);
  EXPECT_EQ(a["lost_track_events"], 3);  // a1: frames 1-2 and 4; a2: frames 0-3
  EXPECT_EQ(a["longest_lost_track_frames"], 4);
  ASSERT_TRUE(a["joint_error_mm"].is_object()) << a.dump();
  EXPECT_DOUBLE_EQ(a["joint_error_mm"]["thorax"].get<double>(), (640.0 + 400.0) / 10);
  EXPECT_DOUBLE_EQ(a["joint_error_mm"]["left_knee"].get<double>(), 30.0 / 10);
  EXPECT_DOUBLE_EQ(a["joint_error_mm"]["head"].get<double>(), 30.0);  // its null left out
  EXPECT_TRUE(a["joint_error_mm"]["pelvis"].is_null());               // never recorded
  ASSERT_EQ(a["run_list"].size(), 2u);
  EXPECT_EQ(a["run_list"][0]["lost_track_events"], 2);
  EXPECT_EQ(a["run_list"][0]["longest_lost_track_frames"], 2);

  // The old run: shares and lost track from its costs and errors, no per-joint means.
  const Json& b = GroupOf(report, "jump", "B");
  EXPECT_EQ(b["frames"], 2);
  EXPECT_DOUBLE_EQ(b["search_failed_share"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(b["likelihood_failed_share"].get<double>(), 0.0);
  EXPECT_EQ(b["lost_track_events"], 0);
  EXPECT_TRUE(b["joint_error_mm"].is_null());
  // The run without frames.jsonl: counted, nothing diagnosed.
  const Json& w = GroupOf(report, "walk", "A");
  EXPECT_EQ(w["runs"], 1);
  EXPECT_EQ(w["runs_with_frames"], 0);
  EXPECT_TRUE(w["search_failed_share"].is_null());

  // The pictures: one per (sequence, configuration) with frames, one per-joint chart for jump.
  const cv::Mat over = cv::imread(out + "/report/error_over_frames_jump_A.png");
  ASSERT_FALSE(over.empty());
  EXPECT_EQ(over.cols, 1000);
  EXPECT_EQ(over.rows, 520);
  EXPECT_FALSE(cv::imread(out + "/report/error_over_frames_jump_B.png").empty());
  EXPECT_FALSE(fs::exists(out + "/report/error_over_frames_walk_A.png"));
  const cv::Mat joints = cv::imread(out + "/report/per_joint_jump.png");
  ASSERT_FALSE(joints.empty());
  EXPECT_EQ(joints.cols, 1200);
  EXPECT_EQ(joints.rows, 540);
  EXPECT_FALSE(fs::exists(out + "/report/per_joint_walk.png"));
}

// With /output/truth_optimum the truth's cost is the cheaper of the true state and its
// refinement: an estimate cheaper than the true state but dearer than the optimum near it is a
// search failure, not the likelihood's. A smoothed run is judged by its raw estimate's error.
TEST(ReportDiagnosis, TheTruthsRefinedOptimumIsTheTruthsCost) {
  const std::string out = testing::FreshDir("report_truth_optimum");
  std::vector<Json> f = {Frame(0, 100, 1.0, 2.0), Frame(1, 100, 1.0, 2.0), Frame(2, 100, 1.0, 0.5),
                         Frame(3, 100, 1.0, 2.0)};
  f[0]["cost_truth_optimum"] = 0.5;  // the optimum near the truth beats the estimate: search
  f[1]["cost_truth_optimum"] = 1.5;  // still dearer than the estimate: likelihood
  f[3]["raw_error_mm"] = 40.0;       // smoothed: the raw estimate, 40 mm off, is judged
  WriteFrames(out + "/r", f);        // frames 2 and 3 record no optimum: their true state decides
  WriteFileAtomic(
      out + "/summary.json",
      Json{{"experiment", "hand"}, {"runs", Json::array({RunSummary("r", "data/jump", "A")})}}
          .dump());
  ASSERT_EQ(testing::Shell(kMocap + " report --no-plots " + out, out + "/../truth_optimum.log"), 0)
      << ReadFile(out + "/../truth_optimum.log");
  const Json report = Json::parse(ReadFile(out + "/report.json"));
  const Json& g = GroupOf(report, "jump", "A");
  EXPECT_EQ(g["search_failed_frames"], 2);
  EXPECT_EQ(g["likelihood_failed_frames"], 1);
}

TEST(ReportDiagnosis, NoPlotsWritesTheJsonAndNoPictures) {
  const std::string out = HandMadeResults("report_no_plots");
  ASSERT_EQ(testing::Shell(kMocap + " report --no-plots " + out, out + "/../report_no_plots.log"),
            0)
      << ReadFile(out + "/../report_no_plots.log");
  EXPECT_TRUE(fs::exists(out + "/report.json"));
  EXPECT_FALSE(fs::exists(out + "/report"));
}

// A frames.jsonl line with a bad value is named by file, line and key, not a json.exception.
TEST(ReportDiagnosis, BadFrameValueNamesFileLineAndKey) {
  struct Case {
    std::string line, expected;
  };
  const std::vector<Case> cases = {
      {R"({"frame": 1, "error_mm": 3, "cost_estimate": 1, "cost_truth": "cheap"})",
       "line 3: /cost_truth: must be a number, got \"cheap\""},
      {R"({"frame": 1, "error_mm": 3, "joint_error_mm": {"head": [1]}})",
       "line 3: /joint_error_mm/head: must be a number, got [1]"},
      {R"({"frame": 1, "error_mm": "far"})", "line 3: /error_mm: must be a number, got \"far\""},
      {R"({"error_mm": 3})", "line 3: /frame: missing"},
      {R"({"frame": 1, "error_mm": )", "line 3: invalid JSON"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.line);
    const std::string out = testing::FreshDir("report_bad_frame");
    fs::create_directories(out + "/r");
    WriteFileAtomic(out + "/r/frames.jsonl", "{\"mocap_version\": \"test\"}\n" +
                                                 Frame(0, 1, 1, 1).dump() + "\n" + c.line + "\n");
    WriteFileAtomic(
        out + "/summary.json",
        Json{{"experiment", "x"}, {"runs", Json::array({RunSummary("r", "data/walk", "c")})}}
            .dump());
    const std::string log = out + "/../report_bad_frame.log";
    EXPECT_EQ(testing::Shell(kMocap + " report " + out, log), 1);
    const std::string printed = ReadFile(log);
    EXPECT_NE(printed.find(out + "/r/frames.jsonl: " + c.expected), std::string::npos) << printed;
    EXPECT_EQ(printed.find("json.exception"), std::string::npos) << printed;
  }
}

}  // namespace
}  // namespace mocap
