// `mocap check` refuses everything `mocap run` would refuse, with the JSON path or the file at
// fault, and `mocap bench` goes through the same checks (one tracker, one way through).
#include <gtest/gtest.h>

#include <filesystem>
#include <map>

#include "mocap/config.h"
#include "mocap/io.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";
const std::string kPlugins = std::string(" --plugin-dir ") + MOCAP_PLUGIN_DIR;

// A 2-frame synthetic walk (25-DOF cone body), shared by the tests of this file.
std::string Walk() {
  auto registry = testing::BuildTreeRegistry();
  const Json empty = Json::object();
  auto model = registry->CreateModel("cone_body", ConfigNode(empty, "/o"), "/t");
  return testing::SyntheticWalk("check_walk", *model, 5);
}

Json Manifest(const std::string& data) {
  return Json::parse(R"({
    "name": "check",
    "dataset": {"path": ")" +
                     data + R"("},
    "model": {"type": "cone_body"},
    "likelihood": {"type": "ocm"},
    "search": [{"type": "isa", "options": {"layers": 2, "particles": 10}}],
    "output": {"overlays": 0}
  })");
}

struct Outcome {
  int status;
  std::string output;
};

Outcome Mocap(const std::string& command, const Json& manifest, const std::string& name) {
  const std::string dir = testing::FreshDir("check_" + name);
  WriteFileAtomic(dir + "/m.json", manifest.dump(2));
  const std::string log = dir + "/log";
  const int status = testing::Shell(kMocap + " " + command + " " + dir + "/m.json" + kPlugins +
                                        (command == "run" ? " --out " + dir + "/out" : ""),
                                    log);
  return {status, ReadFile(log)};
}

// The cases, each with the text its error must contain. Every one passed `check` before.
struct Case {
  std::string name;
  std::function<Json(const std::string& walk)> manifest;
  std::string error;
};

std::vector<Case> Cases() {
  return {
      {"hd_without_per_link_costs",
       [](const std::string& w) {
         Json m = Manifest(w);
         m["likelihood"]["options"] = {{"decompose", false}};
         m["search"][0]["type"] = "hd_isa";
         return m;
       },
       "/search/0/type: hd_isa with likelihood \"ocm\": the decomposed search needs per-link "
       "costs"},
      {"partitioned_without_per_link_costs",
       [](const std::string& w) {
         Json m = Manifest(w);
         m["likelihood"] = {{"type", "silhouette"}, {"options", {{"decompose", false}}}};
         m["search"] = Json::array({{{"type", "partitioned"}}});
         return m;
       },
       "/search/0/type: partitioned with likelihood \"silhouette\": partitioned sampling needs "
       "per-link costs"},
      {"second_stage_is_checked_too",
       [](const std::string& w) {
         Json m = Manifest(w);
         m["likelihood"]["options"] = {{"decompose", false}};
         m["search"].push_back({{"type", "hd_apf"}});
         return m;
       },
       "/search/1/type: hd_apf"},
      {"model_state_size_differs_from_the_sequence",
       [](const std::string& w) {
         Json m = Manifest(w);
         m["model"]["options"] = {{"ankles", true}};
         return m;
       },
       "/model: " + std::string("WALK") +
           "/ground_truth/states.csv has states of size 25, the model's state has size 27"},
      {"synthesized_state_size_differs",
       [](const std::string&) {
         Json m = Manifest(testing::FreshDir("check_never_made") + "/seq");
         m["dataset"]["synthesize"] = {{"frames", 2}};
         m["model"]["options"] = {{"ankles", true}};
         return m;
       },
       "/model: the synthesized sequence (/dataset/synthesize) has states of size 25, the model's "
       "state has size 27"},
      {"no_sequence_and_nothing_to_synthesize",
       [](const std::string&) { return Manifest(testing::FreshDir("check_empty") + "/nothing"); },
       "/dataset/path: "},
      {"dataset_path_is_a_users_file",
       [](const std::string&) {
         const std::string file = testing::FreshDir("check_users_file") + "/notes.txt";
         WriteFileAtomic(file, "mine");
         Json m = Manifest(file);
         m["dataset"]["synthesize"] = {{"frames", 2}};
         return m;
       },
       "/dataset/path: "},
      {"first_frame_beyond_the_sequence",
       [](const std::string& w) {
         Json m = Manifest(w);
         m["dataset"]["first_frame"] = 5;
         return m;
       },
       "/dataset/first_frame: sequence " + std::string("WALK") + " has only 2 frames"},
      {"sequence_without_ground_truth",
       [](const std::string& w) {
         const std::string copy = testing::FreshDir("check_no_truth") + "/seq";
         fs::copy(w, copy, fs::copy_options::recursive);
         fs::remove_all(copy + "/ground_truth");
         return Manifest(copy);
       },
       "no ground truth (ground_truth/endpoints.csv) to start from: give a starting pose in "
       "/start/pose"},
      {"mocap_clip_missing",
       [](const std::string&) {
         Json m = Manifest(testing::FreshDir("check_no_clip") + "/seq");
         m["dataset"]["synthesize"] = {{"frames", 2},
                                       {"mocap", {{"file", "/nonexistent/clip.bvh"}}}};
         m["model"]["options"] = {{"ankles", true}};
         return m;
       },
       "/dataset/synthesize/mocap/file: "},
      {"mocap_window_beyond_the_clip_at_speed",
       [](const std::string& w) {
         // A clip of 3 frames at 120 Hz (the walk's own sequence has none: write one).
         const std::string dir = testing::FreshDir("check_short_clip");
         WriteFileAtomic(dir + "/clip.bvh",
                         "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition "
                         "Yposition Zposition\n End Site\n {\n  OFFSET 0 10 0\n }\n}\n"
                         "MOTION\nFrames: 3\nFrame Time: .0083333\n0 0 0\n1 0 0\n2 0 0\n");
         Json m = Manifest(dir + "/seq");
         // 2 frames at 60 Hz need clip frames 0 and 2 at speed 1, 0 and 4 at speed 2.
         m["dataset"]["synthesize"] = {{"frames", 2},
                                       {"mocap", {{"file", dir + "/clip.bvh"}, {"speed", 2}}}};
         m["model"]["options"] = {{"ankles", true}};
         (void)w;
         return m;
       },
       "/dataset/synthesize/mocap/first_frame: "},
      {"unknown_prediction",
       [](const std::string& w) {
         Json m = Manifest(w);
         m["prediction"] = {{"type", "kalman"}};
         return m;
       },
       "/prediction/type: "},
      {"girth_fit_with_a_model_without_girth",
       [](const std::string& w) {
         Json m = Manifest(w);  // the cone body has no option "girth"
         m["start"] = {{"girth", {{"fit", true}}}};
         return m;
       },
       "/start/girth/fit: the model cannot change its girth: "},
      {"girth_range_upside_down",
       [](const std::string& w) {
         Json m = Manifest(w);
         m["start"] = {{"girth", {{"fit", true}, {"min", 1.2}, {"max", 0.9}}}};
         return m;
       },
       "/start/girth/max: must be >= min"},
  };
}

std::string Expected(std::string error, const std::string& walk) {
  const auto at = error.find("WALK");
  if (at != std::string::npos) error.replace(at, 4, walk);
  return error;
}

TEST(Check, RefusesWhatRunRefuses) {
  const std::string walk = Walk();
  for (const Case& c : Cases()) {
    const Json m = c.manifest(walk);
    const Outcome check = Mocap("check", m, c.name);
    EXPECT_EQ(check.status, 1) << c.name << ": " << check.output;
    EXPECT_NE(check.output.find(Expected(c.error, walk)), std::string::npos)
        << c.name << ": expected \"" << Expected(c.error, walk) << "\" in\n"
        << check.output;
    const Outcome run = Mocap("run", m, c.name + "_run");
    EXPECT_EQ(run.status, 1) << c.name << ": " << run.output;
    EXPECT_NE(run.output.find(Expected(c.error, walk)), std::string::npos)
        << c.name << " (run): " << run.output;
  }
  // The user's file that /dataset/path named is still there, unchanged.
  EXPECT_EQ(ReadFile(std::string(MOCAP_BINARY_DIR) + "/test_output/check_users_file/notes.txt"),
            "mine");
}

TEST(Check, AcceptsAGoodManifestAndRunAgrees) {
  const std::string walk = Walk();
  const Outcome check = Mocap("check", Manifest(walk), "good");
  EXPECT_EQ(check.status, 0) << check.output;
  const Outcome run = Mocap("run", Manifest(walk), "good_run");
  EXPECT_EQ(run.status, 0) << run.output;
}

// mocap bench with a 27-DOF model on a 25-DOF sequence corrupted the heap; now it refuses the
// combination as run does.
TEST(Bench, RefusesAModelOfAnotherStateSizeAsRunDoes) {
  const std::string walk = Walk();
  Json m = Manifest(walk);
  m["model"] = {{"type", "skinned_mesh"}};  // 27 DOF by default
  const std::string dir = testing::FreshDir("check_bench");
  WriteFileAtomic(dir + "/m.json", m.dump(2));
  const int status =
      testing::Shell(kMocap + " bench " + dir + "/m.json --frames 1" + kPlugins, dir + "/log");
  const std::string out = ReadFile(dir + "/log");
  EXPECT_EQ(status, 1) << out;
  EXPECT_NE(out.find("has states of size 25, the model's state has size 27"), std::string::npos)
      << out;
}

// mocap bench prints where the time goes (the profiler's split) and writes every figure as JSON;
// the split's call counts are those of the search's budget (no timing is checked).
TEST(Bench, PrintsTheSplitAndWritesItsFiguresAsJson) {
  const std::string walk = Walk();
  const std::string dir = testing::FreshDir("check_bench_split");
  WriteFileAtomic(dir + "/m.json", Manifest(walk).dump(2));
  const int status = testing::Shell(kMocap + " bench " + dir + "/m.json --frames 1 --poses 10" +
                                        " --threads 1 --json " + dir + "/bench.json" + kPlugins,
                                    dir + "/log");
  const std::string out = ReadFile(dir + "/log");
  ASSERT_EQ(status, 0) << out;
  for (const char* line : {"pose evaluation", "tracking", "split", "prepare/distance_transform",
                           "search/evaluate", "evaluate/obs_to_model", "search's own work"}) {
    EXPECT_NE(out.find(line), std::string::npos) << line << "\n" << out;
  }
  const Json bench = Json::parse(ReadFile(dir + "/bench.json"));
  ASSERT_EQ(bench["configurations"].size(), 1u);
  const Json& c = bench["configurations"][0];
  EXPECT_EQ(c["model"], "cone_body");
  EXPECT_EQ(c["samples_per_frame"], 20);  // isa 2 x 10
  EXPECT_GT(c["us_per_pose_per_camera"].get<double>(), 0);
  const int cameras = c["cameras"];
  std::map<std::string, std::int64_t> calls;
  std::map<std::string, std::string> parent;
  for (const Json& s : c["split"]["stages"]) {
    calls[s["stage"]] = s["calls"];
    parent[s["stage"]] = s["parent"];
  }
  EXPECT_EQ(calls["prepare"], 1);
  EXPECT_EQ(calls["search"], 1);
  EXPECT_EQ(calls["search/evaluate"], 2);  // one batch per layer
  EXPECT_EQ(calls["evaluate/pose_mesh"], 20);
  EXPECT_EQ(calls["evaluate/camera"], 20 * cameras);
  EXPECT_EQ(calls["evaluate/contours"], 20 * cameras);
  EXPECT_EQ(calls["prepare/foreground"], cameras);
  EXPECT_EQ(parent["evaluate/contours"], "evaluate/camera");
  EXPECT_EQ(parent["evaluate/camera"], "search/evaluate");
  EXPECT_EQ(parent["search/evaluate"], "search");
  EXPECT_TRUE(c["split"]["search_own_work_ms"].is_number());
  // Written atomically: nothing but the manifest, the log and the figures in the folder.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 3);
}

// A stage's own scopes nest under it in the split: the flow stage's optical flow and fit under
// search/flow, once a camera on the second frame (the first has nothing to follow).
TEST(Bench, NestsAStagesOwnScopes) {
  const std::string walk = Walk();  // two frames
  const std::string dir = testing::FreshDir("check_bench_flow");
  Json m = Manifest(walk);
  m["search"] = Json::array(
      {{{"type", "flow"}}, {{"type", "isa"}, {"options", {{"layers", 2}, {"particles", 10}}}}});
  WriteFileAtomic(dir + "/m.json", m.dump(2));
  const int status = testing::Shell(kMocap + " bench " + dir + "/m.json --frames 2 --poses 10" +
                                        " --threads 1 --json " + dir + "/bench.json" + kPlugins,
                                    dir + "/log");
  const std::string out = ReadFile(dir + "/log");
  ASSERT_EQ(status, 0) << out;
  const Json bench = Json::parse(ReadFile(dir + "/bench.json"));
  const Json& c = bench["configurations"][0];
  std::map<std::string, std::int64_t> calls;
  std::map<std::string, std::string> parent;
  for (const Json& s : c["split"]["stages"]) {
    calls[s["stage"]] = s["calls"];
    parent[s["stage"]] = s["parent"];
  }
  EXPECT_EQ(parent["search/flow"], "search");
  EXPECT_EQ(parent["search/flow/dis"], "search/flow");
  EXPECT_EQ(parent["search/flow/fit"], "search/flow");
  EXPECT_EQ(calls["search/flow"], 2);
  EXPECT_EQ(calls["search/flow/dis"], static_cast<std::int64_t>(c["cameras"]));
  EXPECT_EQ(calls["search/flow/fit"], 1);
  EXPECT_NE(out.find("(rest of search/flow)"), std::string::npos) << out;
}

// The budget a run reports is what it evaluates, for every stage, also on the 12-link body.
TEST(Run, ReportsTheSamplesItEvaluates) {
  const std::string walk = Walk();
  const std::string copy = testing::FreshDir("check_budget");
  Json m = Manifest(walk);
  m["search"] = Json::array({{{"type", "partitioned"}, {"options", {{"particles", 6}}}},
                             {{"type", "hd_isa"}, {"options", {{"layers", 2}, {"particles", 8}}}}});
  WriteFileAtomic(copy + "/m.json", m.dump(2));
  ASSERT_EQ(testing::Shell(kMocap + " run " + copy + "/m.json --out " + copy + "/out" + kPlugins,
                           copy + "/log"),
            0)
      << ReadFile(copy + "/log");
  const Json s = Json::parse(ReadFile(copy + "/out/summary.json"));
  const Json& r = s["runs"][0];
  // partitioned: 6 x (1 sweep x 10 links + 1); hd_isa: 2 x 8.
  EXPECT_EQ(r["samples_per_frame"], 6 * 11 + 16);
  EXPECT_EQ(r["likelihood_evaluations"], 2 * (6 * 11 + 16));
}

}  // namespace
}  // namespace mocap
