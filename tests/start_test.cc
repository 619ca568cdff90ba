// Runs without ground truth: a starting pose from the manifest, automatic initialisation from the
// silhouettes, the image-fit measures recorded instead of errors, and the report that shows them.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "mocap/config.h"
#include "mocap/io.h"
#include "mocap/synth.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";
const std::string kPlugins = std::string(" --plugin-dir ") + MOCAP_PLUGIN_DIR;

// A 4-frame synthetic walk (cone body), made once.
std::string Walk() {
  const std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_output/start_walk";
  if (!fs::exists(dir + "/sequence.json")) {
    auto registry = testing::BuildTreeRegistry();
    const Json empty = Json::object();
    auto model = registry->CreateModel("cone_body", ConfigNode(empty, "/o"), "/t");
    SynthOptions o;
    o.frames = 4;
    o.seed = 6;
    SynthesizeInPlace(*model, o, dir, nullptr, {},
                      [&dir] { return fs::exists(dir + "/sequence.json"); });
  }
  return dir;
}

Json Manifest(const std::string& data, const std::string& out) {
  return Json::parse(R"({
    "name": "start",
    "seed": 2,
    "dataset": {"path": ")" +
                     data + R"("},
    "model": {"type": "cone_body"},
    "likelihood": {"type": "ocm"},
    "search": [{"type": "isa", "options": {"layers": 5, "particles": 40}}],
    "output": {"dir": ")" +
                     out +
                     R"(", "overlays": 1}
  })");
}

std::vector<Json> FrameRecords(const std::string& path) {
  std::ifstream in(path);
  std::vector<Json> out;
  std::string line;
  std::getline(in, line);  // provenance
  while (std::getline(in, line)) out.push_back(Json::parse(line));
  return out;
}

TEST(StartWithoutTruth, APoseFromTheManifestTracksAndRecordsTheImageFit) {
  const std::string dir = testing::FreshDir("start_pose");
  const std::string seq = dir + "/seq";
  fs::copy(Walk(), seq, fs::copy_options::recursive);
  fs::remove_all(seq + "/ground_truth");
  fs::remove(seq + "/synth_request.json");
  // The true first state, written as a user would: named links, degrees and mm.
  const std::vector<double> truth = [] {
    std::ifstream in(Walk() + "/ground_truth/states.csv");
    std::string header, row;
    std::getline(in, header);
    std::getline(in, row);
    std::vector<double> v;
    std::stringstream ss(row);
    for (std::string c; std::getline(ss, c, ',');) v.push_back(std::stod(c));
    return std::vector<double>(v.begin() + 1, v.end());
  }();
  ASSERT_EQ(truth.size(), 25u);
  const double deg = 180 / M_PI;
  Json m = Manifest(seq, dir + "/out");
  m["start"] = {
      {"pose",
       {{"torso", {truth[0], truth[1], truth[2], truth[3] * deg, truth[4] * deg, truth[5] * deg}},
        {"left_upper_leg", {truth[15] * deg, truth[16] * deg, truth[17] * deg}},
        {"right_upper_leg", {truth[19] * deg, truth[20] * deg, truth[21] * deg}}}}};
  WriteFileAtomic(dir + "/m.json", m.dump(2));
  ASSERT_EQ(
      testing::Shell(kMocap + " run " + dir + "/m.json --threads 2" + kPlugins, dir + "/run.log"),
      0)
      << ReadFile(dir + "/run.log");
  const std::vector<Json> frames = FrameRecords(dir + "/out/start/frames.jsonl");
  ASSERT_EQ(frames.size(), 4u);
  for (const Json& f : frames) {
    EXPECT_FALSE(f.contains("error_mm")) << f.dump();
    EXPECT_FALSE(f.contains("joint_error_mm"));
    ASSERT_TRUE(f.contains("silhouette_overlap"));
    ASSERT_EQ(f["silhouette_overlap"].size(), 4u);
    for (const auto& o : f["silhouette_overlap"]) EXPECT_GT(o.get<double>(), 0.4);
    EXPECT_TRUE(f["cost"].is_number());
  }
  EXPECT_FALSE(frames[0].contains("jitter_mm"));  // no frame before the first
  EXPECT_GT(frames[1]["jitter_mm"].get<double>(), 0.0);
  const Json run = Json::parse(ReadFile(dir + "/out/start/run.json"));
  EXPECT_FALSE(run.contains("error_mm"));
  EXPECT_EQ(run["start"]["method"], "pose");
  EXPECT_GT(run["image_fit"]["silhouette_overlap"].get<double>(), 0.4);
  EXPECT_TRUE(fs::exists(dir + "/out/start/overlay_00000.png"));

  ASSERT_EQ(testing::Shell(kMocap + " report " + dir + "/out --no-plots", dir + "/report.log"), 0)
      << ReadFile(dir + "/report.log");
  const std::string report = ReadFile(dir + "/report.log");
  EXPECT_NE(report.find("Image fit"), std::string::npos) << report;
  EXPECT_EQ(report.find("nan"), std::string::npos) << report;
  // `mocap pose` draws the manifest's starting pose.
  EXPECT_EQ(testing::Shell(kMocap + " pose " + dir + "/m.json --out " + dir + "/pose" + kPlugins,
                           dir + "/pose.log"),
            0)
      << ReadFile(dir + "/pose.log");
  EXPECT_TRUE(fs::exists(dir + "/pose/pose_00000_C1.png"));
}

TEST(StartWithoutTruth, AutomaticInitialisationStartsNearTheTruth) {
  // On the sequence with truth, so that the start can be scored; the truth is not used to start.
  const std::string dir = testing::FreshDir("start_auto");
  Json m = Manifest(Walk(), dir + "/out");
  m["start"] = {{"method", "auto"}, {"auto", {{"frames", 4}}}};
  m["search"][0]["options"] = {{"layers", 8}, {"particles", 100}};
  m["dataset"]["frames"] = 1;
  WriteFileAtomic(dir + "/m.json", m.dump(2));
  ASSERT_EQ(
      testing::Shell(kMocap + " run " + dir + "/m.json --threads 2" + kPlugins, dir + "/run.log"),
      0)
      << ReadFile(dir + "/run.log");
  const Json run = Json::parse(ReadFile(dir + "/out/start/run.json"));
  EXPECT_EQ(run["start"]["method"], "auto");
  EXPECT_NE(run["start"]["source"].get<std::string>().find("automatic initialisation"),
            std::string::npos);
  // The hull measured the generating body's height: the default cone body's lengths.
  EXPECT_NEAR(run["start"]["model_options"]["torso_length"].get<double>(), 520, 10);
  EXPECT_LT(run["error_mm"]["mean"].get<double>(), 40) << run.dump(2);
}

// A subject broader than the model: the girth fit on the first frame finds the difference. Two
// renders of the same clip with the generated skinned body, one 25 % broader; each tracked with
// /start/girth/fit by the skinned_mesh model (generated with the subject's fitted lengths).
TEST(GirthFit, ABroaderSubjectIsFittedBroader) {
  const char* boxing = "/usr/share/assimp/models/BVH/Boxing_Toes.bvh";
  if (!fs::exists(boxing)) GTEST_SKIP() << boxing << " is absent (Debian's assimp-testmodels)";
  const std::string dir = testing::FreshDir("girth_fit");
  auto registry = testing::BuildTreeRegistry();
  const Json empty = Json::object();
  auto cones = registry->CreateModel("cone_body", ConfigNode(empty, "/o"), "/t");
  std::map<double, double> fitted;
  for (double girth : {1.0, 1.25}) {
    SynthOptions o;
    o.frames = 1;
    o.cameras = 3;
    o.width = 328;
    o.height = 245;
    o.focal_px = 400;
    o.seed = 4;
    o.mocap = {{"file", boxing}, {"unit_mm", 10}, {"first_frame", 300}, {"ankles", true}};
    o.mesh = {{"girth", girth}};
    const std::string seq = dir + "/seq_" + std::to_string(girth);
    Synthesize(*cones, o, seq, nullptr);
    Json m = Manifest(seq, dir + "/out_" + std::to_string(girth));
    m["model"] = {{"type", "skinned_mesh"}};
    m["start"] = {{"girth", {{"fit", true}}}};
    m["search"][0]["options"] = {{"layers", 2}, {"particles", 10}};
    WriteFileAtomic(dir + "/m.json", m.dump(2));
    ASSERT_EQ(
        testing::Shell(kMocap + " run " + dir + "/m.json --threads 2" + kPlugins, dir + "/run.log"),
        0)
        << ReadFile(dir + "/run.log");
    const Json run =
        Json::parse(ReadFile(dir + "/out_" + std::to_string(girth) + "/start/run.json"));
    ASSERT_TRUE(run["start"].contains("girth")) << run.dump(2);
    EXPECT_EQ(run["start"]["model_options"]["girth"], run["start"]["girth"]);
    fitted[girth] = run["start"]["girth"].get<double>();
  }
  EXPECT_NEAR(fitted[1.0], 1.0, 0.08);
  EXPECT_NEAR(fitted[1.25] - fitted[1.0], 0.25, 0.06) << fitted[1.0] << " " << fitted[1.25];
}

}  // namespace
}  // namespace mocap
