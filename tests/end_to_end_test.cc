// End-to-end runs of the `mocap` command: a short tracking run, --set, thread-count
// independence, `check` over experiments/, and clear errors on bad input.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "mocap/config.h"
#include "mocap/io.h"
#include "mocap/plugin.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";
const std::string kPlugins = std::string(" --plugin-dir ") + MOCAP_PLUGIN_DIR;

// A 3-frame walk tracked with a small ISA budget.
Json TinyManifest(const std::string& data) {
  return Json::parse(R"({
    "name": "tiny",
    "seed": 4,
    "dataset": {"path": ")" +
                     data + R"(", "synthesize": {"frames": 3, "seed": 2}},
    "model": {"type": "cone_body"},
    "likelihood": {"type": "ocm"},
    "search": [{"type": "isa", "options": {"layers": 4, "particles": 30}}],
    "prediction": {"type": "constant_velocity"},
    "output": {"overlays": 1}
  })");
}

std::string WriteManifest(const std::string& dir, const Json& m) {
  const std::string path = dir + "/manifest.json";
  WriteFileAtomic(path, m.dump(2));
  return path;
}

std::vector<std::string> Lines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

// Runs `plain` and `with` (the same manifest, one key apart) into dir/plain and dir/with and
// returns their runs' frames.jsonl lines; {} (and a test failure naming the log) when one fails.
std::pair<std::vector<std::string>, std::vector<std::string>> RunPlainAndWith(
    const std::string& dir, const Json& plain, const Json& with, const std::string& args) {
  for (const auto& [name, m] : {std::pair<std::string, Json>{"plain", plain}, {"with", with}}) {
    const std::string log = dir + "/" + name + ".log";
    const std::string cmd = kMocap + " run " + WriteManifest(dir, m) + " --out " + dir + "/" + name;
    if (testing::Shell(cmd + args, log) != 0) {
      ADD_FAILURE() << cmd << "\n" << ReadFile(log);
      return {};
    }
  }
  return {Lines(dir + "/plain/tiny/frames.jsonl"), Lines(dir + "/with/tiny/frames.jsonl")};
}

class EndToEnd : public ::testing::Test {
 protected:
  static std::string Data() { return std::string(MOCAP_BINARY_DIR) + "/test_output/e2e_walk"; }
};

TEST_F(EndToEnd, ThreeFrameRunWritesTheOutputContract) {
  const std::string dir = testing::FreshDir("e2e_run");
  const std::string manifest = WriteManifest(dir, TinyManifest(Data()));
  ASSERT_EQ(testing::Shell(kMocap + " run " + manifest + " --out " + dir + "/out" + kPlugins,
                           dir + "/log"),
            0)
      << ReadFile(dir + "/log");
  const Json s = Json::parse(ReadFile(dir + "/out/summary.json"));
  ASSERT_EQ(s["runs"].size(), 1u);
  const Json& r = s["runs"][0];
  for (const char* key :
       {"name", "sequence", "model", "likelihood", "search", "samples_per_frame", "seed", "frames",
        "error_mm", "relative_error_mm", "seconds_per_frame", "likelihood_evaluations"}) {
    EXPECT_TRUE(r.contains(key)) << key;
  }
  EXPECT_EQ(r["frames"], 3);
  EXPECT_EQ(r["samples_per_frame"], 120);
  EXPECT_EQ(r["likelihood_evaluations"], 360);
  EXPECT_EQ(r["search"], Json::array({"isa"}));
  // Tracking from the true first pose keeps the error small even with this tiny budget.
  EXPECT_LT(r["error_mm"]["mean"].get<double>(), 80.0);
  EXPECT_GT(r["error_mm"]["mean"].get<double>(), 0.0);
  const auto lines = Lines(dir + "/out/" + r["name"].get<std::string>() + "/frames.jsonl");
  ASSERT_EQ(lines.size(), 4u);
  const Json provenance = Json::parse(lines[0]);
  for (const char* key : {"mocap_version", "git_commit", "manifest", "plugins", "seed", "host"}) {
    EXPECT_TRUE(provenance.contains(key)) << key;
  }
  EXPECT_EQ(Json::parse(lines[1])["pose"].size(), 25u);
  EXPECT_TRUE(fs::exists(dir + "/out/tiny/overlay_00000.png"));
  // Re-running skips the finished run.
  ASSERT_EQ(testing::Shell(kMocap + " run " + manifest + " --out " + dir + "/out" + kPlugins,
                           dir + "/log2"),
            0);
  EXPECT_NE(ReadFile(dir + "/log2").find("skipped"), std::string::npos);
  // `mocap report` prints the tables and writes report.csv with this run's numbers.
  ASSERT_EQ(testing::Shell(kMocap + " report " + dir + "/out", dir + "/report"), 0)
      << ReadFile(dir + "/report");
  const std::string printed = ReadFile(dir + "/report");
  EXPECT_NE(printed.find("Table 1 shape"), std::string::npos) << printed;
  const auto csv = Lines(dir + "/out/report.csv");
  ASSERT_EQ(csv.size(), 3u);  // header, the sequence's row, OVERALL
  EXPECT_EQ(csv[0].rfind("sequence,config,runs,samples_per_frame,abs_mean_mm", 0), 0u);
  std::vector<std::string> cells;
  std::stringstream row(csv[1]);
  for (std::string c; std::getline(row, c, ',');) cells.push_back(c);
  ASSERT_EQ(cells.size(), 14u) << csv[1];
  EXPECT_EQ(cells[0], "e2e_walk");
  EXPECT_EQ(cells[2], "1");
  EXPECT_EQ(cells[3], "120");
  EXPECT_NEAR(std::stod(cells[4]), r["error_mm"]["mean"].get<double>(), 1e-3);
  EXPECT_NEAR(std::stod(cells[6]), r["error_mm"]["std"].get<double>(), 1e-3);
  EXPECT_NEAR(std::stod(cells[7]), r["relative_error_mm"]["mean"].get<double>(), 1e-3);
  EXPECT_NEAR(std::stod(cells[11]), r["image_fit"]["silhouette_overlap"].get<double>(), 1e-3);
  EXPECT_NEAR(std::stod(cells[12]), r["image_fit"]["jitter_mm"].get<double>(), 1e-3);
  EXPECT_EQ(csv[2].rfind("OVERALL,", 0), 0u);
}

TEST_F(EndToEnd, SetChangesTheRunAndIsRecorded) {
  const std::string dir = testing::FreshDir("e2e_set");
  const std::string manifest = WriteManifest(dir, TinyManifest(Data()));
  ASSERT_EQ(testing::Shell(kMocap + " run " + manifest + " --max-frames 1 --out " + dir +
                               "/out --set /search/0/options/particles=10" + kPlugins,
                           dir + "/log"),
            0)
      << ReadFile(dir + "/log");
  const Json s = Json::parse(ReadFile(dir + "/out/summary.json"));
  EXPECT_EQ(s["runs"][0]["samples_per_frame"], 40);
  EXPECT_EQ(s["manifest"]["overrides"][0], "/search/0/options/particles=10");
  const Json provenance = Json::parse(Lines(dir + "/out/tiny/frames.jsonl")[0]);
  EXPECT_EQ(provenance["manifest"]["search"][0]["options"]["particles"], 10);
}

// /output/truth_optimum refines the true state on every frame for the diagnosis: each frame
// records the optimum's cost (never above the true state's: the refinement keeps its start
// otherwise) and error, and the run's own estimates and counts are those of a run without it.
TEST_F(EndToEnd, TruthOptimumIsRecordedAndLeavesTheTrackAsItIs) {
  const std::string dir = testing::FreshDir("e2e_truth_optimum");
  Json plain = TinyManifest(Data());
  Json with = plain;
  with["output"]["truth_optimum"] = true;
  const auto [a, b] = RunPlainAndWith(dir, plain, with, " --max-frames 2" + kPlugins);
  ASSERT_EQ(a.size(), 3u);
  ASSERT_EQ(b.size(), 3u);
  for (size_t i = 1; i < a.size(); ++i) {
    const Json fa = Json::parse(a[i]), fb = Json::parse(b[i]);
    EXPECT_EQ(fa["pose"], fb["pose"]) << "frame " << i;
    EXPECT_EQ(fa["evaluations"], fb["evaluations"]);
    EXPECT_FALSE(fa.contains("cost_truth_optimum"));
    ASSERT_TRUE(fb.contains("cost_truth_optimum")) << b[i];
    EXPECT_LE(fb["cost_truth_optimum"].get<double>(), fb["cost_truth"].get<double>());
    // The cone body renders the walk itself: the optimum stays by the true state.
    EXPECT_LT(fb["truth_optimum_error_mm"].get<double>(), 20.0) << b[i];
  }
}

// A model with a chest tracks a sequence whose true states are of the rigid torso (the cone
// walk, 25 coordinates): the run starts from the truth with a straight spine, its diagnosis
// evaluates that truth, and the chest's block is searched like any other.
TEST_F(EndToEnd, AChestModelTracksASequenceOfTheRigidTorso) {
  const std::string dir = testing::FreshDir("e2e_chest");
  const Json plain = TinyManifest(Data());
  Json with = plain;
  with["model"]["options"] = {{"chest", true}};
  const auto [a, b] = RunPlainAndWith(dir, plain, with, kPlugins);
  ASSERT_EQ(a.size(), 4u);
  ASSERT_EQ(b.size(), 4u);
  bool bent = false;
  for (size_t i = 1; i < b.size(); ++i) {
    const Json fa = Json::parse(a[i]), fb = Json::parse(b[i]);
    ASSERT_EQ(fa["pose"].size(), 25u);
    ASSERT_EQ(fb["pose"].size(), 28u) << b[i];
    // The lifted truth is the same pose: it costs what it costs the rigid model (the cone
    // surfaces differ only by the ring where the torso is cut).
    ASSERT_TRUE(fb.contains("cost_truth")) << b[i];
    EXPECT_NEAR(fb["cost_truth"].get<double>(), fa["cost_truth"].get<double>(), 0.03) << b[i];
    // This budget (120 samples) tracks the walk poorly with either model; the chest's three
    // coordinates more do not make it much worse.
    EXPECT_LT(fb["error_mm"].get<double>(), fa["error_mm"].get<double>() + 20.0) << b[i];
    for (int k = 25; k < 28; ++k) bent = bent || fb["pose"][k].get<double>() != 0.0;
  }
  EXPECT_TRUE(bent) << "the chest's block never moved";
}

// /smoothing reports the track smoothed over +-lag frames: the tracking itself is the same as
// without it (raw_pose), the ends are raw, and an inner frame's position is the quadratic
// Savitzky-Golay combination of the raw ones.
TEST_F(EndToEnd, SmoothingReportsTheSmoothedTrackAndTracksAsWithout) {
  const std::string dir = testing::FreshDir("e2e_smoothing");
  Json plain = TinyManifest(std::string(MOCAP_BINARY_DIR) + "/test_output/e2e_walk6");
  plain["dataset"]["synthesize"]["frames"] = 6;
  Json with = plain;
  with["smoothing"] = {{"lag", 2}};
  const auto [a, b] = RunPlainAndWith(dir, plain, with, kPlugins);
  ASSERT_EQ(a.size(), 7u);
  ASSERT_EQ(b.size(), 7u);
  std::vector<Json> raw, smoothed;
  for (size_t i = 1; i < a.size(); ++i) {
    const Json fa = Json::parse(a[i]), fb = Json::parse(b[i]);
    EXPECT_EQ(fb["raw_pose"], fa["pose"]) << "frame " << i - 1;
    EXPECT_EQ(fb["raw_error_mm"], fa["error_mm"]);
    raw.push_back(fa["pose"]);
    smoothed.push_back(fb["pose"]);
  }
  EXPECT_EQ(smoothed[0], raw[0]);
  EXPECT_EQ(smoothed[5], raw[5]);
  EXPECT_NE(smoothed[2], raw[2]);
  const double w[5] = {-3 / 35.0, 12 / 35.0, 17 / 35.0, 12 / 35.0, -3 / 35.0};
  for (int d = 0; d < 3; ++d) {  // the torso's position, mm
    double expected = 0;
    for (int k = 0; k < 5; ++k) expected += w[k] * raw[k][d].get<double>();
    EXPECT_NEAR(smoothed[2][d].get<double>(), expected, 1e-9) << "coordinate " << d;
  }
  const Json summary = Json::parse(ReadFile(dir + "/with/summary.json"));
  EXPECT_EQ(summary["runs"][0]["frames"], 6);
}

TEST_F(EndToEnd, SameSeedSameResultsWithOneOrTwoThreads) {
  const std::string dir = testing::FreshDir("e2e_threads");
  const std::string manifest = WriteManifest(dir, TinyManifest(Data()));
  for (int t : {1, 2}) {
    ASSERT_EQ(testing::Shell(kMocap + " run " + manifest + " --max-frames 2 --threads " +
                                 std::to_string(t) + " --out " + dir + "/t" + std::to_string(t) +
                                 kPlugins,
                             dir + "/log"),
              0)
        << ReadFile(dir + "/log");
  }
  const std::string a = ReadFile(dir + "/t1/tiny/frames.jsonl");
  EXPECT_FALSE(a.empty());
  EXPECT_EQ(a, ReadFile(dir + "/t2/tiny/frames.jsonl"));
}

TEST_F(EndToEnd, CheckPassesOnEveryExperimentAndFailsWithThePath) {
  const std::string dir = testing::FreshDir("e2e_check");
  int n = 0;
  for (const auto& e : fs::directory_iterator(std::string(MOCAP_SOURCE_DIR) + "/experiments")) {
    if (e.path().extension() != ".json") continue;
    // Manifests over the shared test data (never part of the project) need it to be there.
    if (ReadFile(e.path().string()).find("../shared/data") != std::string::npos &&
        !fs::exists(std::string(MOCAP_SOURCE_DIR) + "/../shared/data")) {
      std::cout << "skipping " << e.path() << ": ../shared/data is absent\n";
      continue;
    }
    // HumanEva is licensed, so not here: its manifests must refuse clearly, naming the root.
    if (ReadFile(e.path().string()).find("\"humaneva\"") != std::string::npos &&
        std::getenv("MOCAP_HUMANEVA_ROOT") == nullptr) {
      EXPECT_EQ(testing::Shell("cd " + std::string(MOCAP_SOURCE_DIR) + " && " + kMocap + " check " +
                                   e.path().string() + kPlugins,
                               dir + "/log"),
                1)
          << e.path();
      EXPECT_NE(ReadFile(dir + "/log").find("/dataset/humaneva/root: not set"), std::string::npos)
          << e.path() << ": " << ReadFile(dir + "/log");
      continue;
    }
    ++n;
    // From the repository root, as the README runs them (relative paths are relative to it).
    EXPECT_EQ(testing::Shell("cd " + std::string(MOCAP_SOURCE_DIR) + " && " + kMocap + " check " +
                                 e.path().string() + kPlugins,
                             dir + "/log"),
              0)
        << e.path() << ": " << ReadFile(dir + "/log");
  }
  EXPECT_GT(n, 0);
  Json broken = TinyManifest(Data());
  broken["search"][0]["options"]["layers"] = 0;
  const std::string path = WriteManifest(dir, broken);
  EXPECT_EQ(testing::Shell(kMocap + " check " + path + kPlugins, dir + "/log"), 1);
  EXPECT_NE(ReadFile(dir + "/log").find("/search/0/options/layers: must be >= 1, got 0"),
            std::string::npos)
      << ReadFile(dir + "/log");
}

// Each bad input: exit status 1, one line of error naming the culprit, no output folder left.
TEST_F(EndToEnd, BadInputGivesOneClearErrorAndNoOutput) {
  const std::string dir = testing::FreshDir("e2e_bad");
  auto expect_error = [&](const std::string& args, const std::string& needle) {
    const std::string out = dir + "/out";
    fs::remove_all(out);
    const int rc =
        testing::Shell(kMocap + " run -q " + args + " --out " + out + kPlugins, dir + "/log");
    // libpng reports its own "libpng error: ..." line to stderr before ours; ours is the last.
    std::string log = ReadFile(dir + "/log");
    if (log.rfind("libpng", 0) == 0) log = log.substr(log.find('\n') + 1);
    EXPECT_EQ(rc, 1) << args << ": " << log;
    EXPECT_NE(log.find(needle), std::string::npos) << args << ": " << log;
    EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
    EXPECT_FALSE(fs::exists(out)) << args << ": output left behind";
  };
  expect_error(dir + "/missing.json", "missing.json: cannot read manifest");
  Json wrong_type = TinyManifest(Data());
  wrong_type["search"][0]["options"]["particles"] = "many";
  // A JSON path comes with the manifest it is in.
  expect_error(WriteManifest(dir, wrong_type),
               "manifest.json: /search/0/options/particles: must be an integer");
  Json unknown = TinyManifest(Data());
  unknown["likelihood"]["type"] = "nope";
  expect_error(WriteManifest(dir, unknown), "/likelihood/type: unknown likelihood plugin \"nope\"");
  // A dataset path that holds something else is not overwritten by the synthesis.
  fs::create_directories(dir + "/notes");
  { std::ofstream(dir + "/notes/keep.txt") << "mine"; }
  expect_error(WriteManifest(dir, TinyManifest(dir + "/notes")),
               "/dataset/path: " + dir + "/notes exists and holds no sequence");
  EXPECT_EQ(ReadFile(dir + "/notes/keep.txt"), "mine");
  // A copy of a real sequence with a calibration file removed, then with a truncated image.
  const std::string seq = dir + "/seq";
  ASSERT_EQ(testing::Shell(kMocap + " synth --frames 2 --out " + seq + kPlugins, dir + "/log"), 0)
      << ReadFile(dir + "/log");
  Json plain = TinyManifest(seq);
  plain["dataset"].erase("synthesize");
  const std::string manifest = WriteManifest(dir, plain);
  fs::copy_file(seq + "/calibration/C2.cal", dir + "/C2.cal");
  fs::remove(seq + "/calibration/C2.cal");
  expect_error(manifest, "calibration/C2.cal");
  fs::copy_file(dir + "/C2.cal", seq + "/calibration/C2.cal");
  const std::string image = seq + "/images/C3/00001.png";
  const std::string bytes = ReadFile(image).substr(0, 40);
  { std::ofstream(image, std::ios::binary | std::ios::trunc) << bytes; }
  expect_error(manifest, "00001.png");
}

// Plugin folders add up: the built-in plugins (next to bin/) are always there, --plugin-dir and
// $MOCAP_PLUGIN_PATH add folders, and a name defined in two of them is refused.
TEST_F(EndToEnd, PluginFoldersAddToTheBuiltInOnes) {
  const std::string dir = testing::FreshDir("e2e_plugins");
  const std::string log = dir + "/log";
  ASSERT_EQ(testing::Shell(kMocap + " plugins", log), 0) << ReadFile(log);
  EXPECT_NE(ReadFile(log).find("model cone_body\n"), std::string::npos) << ReadFile(log);
  EXPECT_NE(ReadFile(log).find("search isa\n"), std::string::npos) << ReadFile(log);
  // The fixture defines a second "cone_body".
  const std::string duplicate = std::string(MOCAP_BINARY_DIR) + "/test_fixtures/duplicate";
  EXPECT_EQ(testing::Shell(kMocap + " plugins --plugin-dir " + duplicate, log), 1);
  EXPECT_NE(ReadFile(log).find("\"cone_body\" (model) is defined twice"), std::string::npos)
      << ReadFile(log);
  EXPECT_EQ(testing::Shell("MOCAP_PLUGIN_PATH=" + duplicate + " " + kMocap + " plugins", log), 1);
  EXPECT_NE(ReadFile(log).find("is defined twice"), std::string::npos) << ReadFile(log);
  // The same folder twice (built-in and --plugin-dir) loads each library once.
  EXPECT_EQ(testing::Shell(kMocap + " plugins" + kPlugins, log), 0) << ReadFile(log);
}

TEST_F(EndToEnd, VersionNamesTheReleaseTheCommitAndThePluginAbi) {
  const std::string dir = testing::FreshDir("e2e_version");
  for (const char* command : {" --version", " version"}) {
    ASSERT_EQ(testing::Shell(kMocap + command, dir + "/log"), 0) << ReadFile(dir + "/log");
    const std::string out = ReadFile(dir + "/log");
    EXPECT_EQ(out.rfind(std::string("mocap ") + MOCAP_VERSION + "\n", 0), 0u) << out;
    EXPECT_NE(out.find("git commit: "), std::string::npos) << out;
    EXPECT_NE(out.find("plugin ABI: " + std::to_string(MOCAP_PLUGIN_ABI_VERSION) + "\n"),
              std::string::npos)
        << out;
  }
}

}  // namespace
}  // namespace mocap
