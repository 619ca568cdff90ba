// Hostile input: every file and option a user can hand us is refused with our one-line message
// naming the file and the JSON path, line, camera or frame, never accepted as garbage, never a
// crash and never nlohmann's or OpenCV's text. Each test failed before its fix.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "mocap/bvh.h"
#include "mocap/camera.h"
#include "mocap/config.h"
#include "mocap/dataset.h"
#include "mocap/io.h"
#include "mocap/likelihood.h"
#include "mocap/manifest.h"
#include "mocap/overlay.h"
#include "mocap/sequence.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";
const std::string kPlugins = std::string(" --plugin-dir ") + MOCAP_PLUGIN_DIR;

using testing::ErrorOf;

// Expects `f` to throw a std::runtime_error (ConfigError is one) whose one-line message contains
// every part and no library text.
void ExpectOurError(const std::function<void()>& f, const std::vector<std::string>& parts) {
  std::string message;
  try {
    f();
    ADD_FAILURE() << "no error; expected one containing '" << parts.front() << "'";
    return;
  } catch (const std::runtime_error& e) {
    message = e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not our error: " << e.what();
    return;
  }
  for (const std::string& p : parts) {
    EXPECT_NE(message.find(p), std::string::npos) << "'" << message << "' lacks '" << p << "'";
  }
  EXPECT_EQ(message.find("json.exception"), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

size_t Count(const std::string& text, const std::string& part) {
  size_t n = 0;
  for (size_t at = text.find(part); at != std::string::npos; at = text.find(part, at + 1)) ++n;
  return n;
}

const char* kManifest = R"({
  "name": "hostile",
  "seed": 1,
  "dataset": {"path": "nowhere"},
  "model": {"type": "cone_body"},
  "likelihood": {"type": "ocm"},
  "search": [{"type": "isa", "options": {"particles": 10}}, {"type": "isa"}]
})";

// Writes `text` as a manifest file of its own and returns the path.
std::string ManifestFile(const std::string& name, const std::string& text) {
  const std::string path = testing::FreshDir("hostile_" + name) + "/m.json";
  WriteFileAtomic(path, text);
  return path;
}

// ---- manifests -----------------------------------------------------------------------------

TEST(ManifestInput, DeepNestingIsRefusedNotACrash) {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  std::string text = kManifest;
  text.insert(text.rfind('}'), R"(, "description": )" + deep);
  const std::string path = ManifestFile("deep", text);
  ExpectOurError([&] { LoadManifest(path, {}); }, {path, "/description/0/0", "nested deeper"});
}

TEST(ManifestInput, OverflowingNumberNamesTheFileAndPath) {
  std::string text = kManifest;
  text.replace(text.find("\"seed\": 1"), 9, "\"seed\": 1e999");
  const std::string path = ManifestFile("overflow", text);
  ExpectOurError([&] { LoadManifest(path, {}); }, {path, "/seed", "1e999"});
}

TEST(ManifestInput, DuplicateKeyIsRefusedWithItsPath) {
  std::string text = kManifest;
  text.replace(text.find("\"path\": \"nowhere\""), 17,
               "\"path\": \"nowhere\", \"path\": \"elsewhere\"");
  const std::string path = ManifestFile("duplicate", text);
  ExpectOurError([&] { LoadManifest(path, {}); }, {path, "/dataset/path", "duplicate key"});
}

TEST(ManifestInput, ZeroFramesIsRefused) {
  std::string text = kManifest;
  text.replace(text.find("\"path\": \"nowhere\""), 17, "\"path\": \"nowhere\", \"frames\": 0");
  const std::string path = ManifestFile("zero_frames", text);
  ExpectOurError([&] { LoadManifest(path, {}); }, {"/dataset/frames", "must be >= 1"});
}

TEST(ManifestInput, GridEditIntoAStringNamesTheAxis) {
  Json m = Json::parse(kManifest);
  m["grid"] = {
      {"axes",
       Json::array({{{"name", "p"}, {"pointer", "/search/0/type/particles"}, {"values", {10}}}})}};
  ExpectOurError([&] { ExpandRuns(m); },
                 {"/grid/axes/0", "/search/0/type holds a string", "'particles'"});
}

TEST(ManifestInput, ParseManifestTextNamesTheSource) {
  ExpectOurError([] { ParseManifestText("{\"name\": 1e400}", "fuzz input", {}); },
                 {"fuzz input: /name: number overflow"});
  ExpectOurError([] { ParseManifestText("{\"name\": ", "fuzz input", {}); },
                 {"fuzz input: invalid JSON: parse error at line 1"});
  EXPECT_EQ(ParseManifestText(kManifest, "text", {"/seed=7"})["seed"], 7);
}

// ---- --set -----------------------------------------------------------------------------------

TEST(OverrideInput, OverflowingNumberIsOurError) {
  Json m = Json::parse(kManifest);
  ExpectOurError([&] { ApplyOverride(&m, "/seed=1e999"); }, {"/seed", "number overflow"});
}

TEST(OverrideInput, InvalidEscapeIsOurError) {
  Json m = Json::parse(kManifest);
  ExpectOurError([&] { ApplyOverride(&m, "/a~2b=1"); }, {"/a~2b", "'~' must be followed"});
}

TEST(OverrideInput, PointerIntoANumberOrAStringIsOurError) {
  Json m = Json::parse(kManifest);
  ExpectOurError([&] { ApplyOverride(&m, "/seed/x=1"); }, {"/seed/x", "/seed holds a number"});
  ExpectOurError([&] { ApplyOverride(&m, "/name/0=1"); }, {"/name/0", "/name holds a string"});
}

TEST(OverrideInput, IndexPastTheEndNamesTheIndex) {
  Json m = Json::parse(kManifest);
  const std::string error = ErrorOf([&] { ApplyOverride(&m, "/search/3={\"type\": \"isa\"}"); });
  EXPECT_NE(error.find("/search/3"), std::string::npos) << error;
  EXPECT_EQ(error.find("/search/2"), std::string::npos) << error;
  EXPECT_EQ(m["search"].size(), 2u);                   // left as it was
  ApplyOverride(&m, "/search/2={\"type\": \"isa\"}");  // one past the end appends
  EXPECT_EQ(m["search"].size(), 3u);
}

TEST(OverrideInput, DeepOrDuplicateValueIsRefused) {
  Json m = Json::parse(kManifest);
  const std::string deep = std::string(1000, '[') + std::string(1000, ']');
  ExpectOurError([&] { ApplyOverride(&m, "/description=" + deep); },
                 {"/description", "nested deeper"});
  ExpectOurError([&] { ApplyOverride(&m, "/model/options={\"a\": 1, \"a\": 2}"); },
                 {"/model/options", "duplicate key \"a\""});
}

// ---- command-line options ------------------------------------------------------------------

struct Outcome {
  int status;
  std::string output;
};

Outcome Mocap(const std::string& name, const std::string& arguments) {
  const std::string log = testing::FreshDir("hostile_cli_" + name) + "/log";
  const int status = testing::Shell(kMocap + " " + arguments, log);
  return {status, ReadFile(log)};
}

TEST(CliOptions, NegativeThreadsIsRefused) {
  const std::string path = ManifestFile("threads", kManifest);
  const Outcome o = Mocap("threads", "check " + path + " --threads -1" + kPlugins);
  EXPECT_EQ(o.status, 2) << o.output;
  EXPECT_NE(o.output.find("--threads must be >= 0"), std::string::npos) << o.output;
}

TEST(CliOptions, ZeroMaxFramesIsRefused) {
  const std::string path = ManifestFile("max_frames", kManifest);
  const Outcome o = Mocap("max_frames", "run " + path + " --max-frames 0" + kPlugins);
  EXPECT_EQ(o.status, 2) << o.output;
  EXPECT_NE(o.output.find("--max-frames must be >= 1"), std::string::npos) << o.output;
}

// ---- sequences: calibration, the subject in view, ground truth -------------------------------

// A private copy of a 2-frame synthetic walk, to spoil one file of.
std::string WalkCopy(const std::string& name) {
  auto registry = testing::BuildTreeRegistry();
  const Json empty = Json::object();
  auto model = registry->CreateModel("cone_body", ConfigNode(empty, "/o"), "/t");
  const std::string walk = testing::SyntheticWalk("hostile_walk", *model, 4);
  const std::string copy = testing::FreshDir("hostile_seq_" + name);
  fs::copy(walk, copy, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  return copy;
}

TEST(DatasetInput, ResolveFramesRefusesZeroFrames) {
  const SequenceReader seq(WalkCopy("frames"));
  Json m = Json::parse(kManifest);
  m["dataset"]["frames"] = 0;
  ExpectOurError([&] { ResolveFrames(m, seq, -1); }, {"/dataset/frames", "must be >= 1"});
  m["dataset"].erase("frames");
  EXPECT_THROW(ResolveFrames(m, seq, 0), std::invalid_argument);
  EXPECT_EQ(ResolveFrames(m, seq, 1).count, 1);
}

TEST(CalibrationInput, MeaninglessCalibrationsAreRefused) {
  const std::string dir = testing::FreshDir("hostile_cal");
  const Camera good =
      MakeLookAtCamera("C1", {0, -4000, 1500}, {0, 0, 1000}, {0, 0, 1}, 656, 490, 620);
  struct Case {
    std::string what;
    std::function<void(Camera*)> spoil;
    std::string error;
  };
  const std::vector<Case> cases = {
      {"singular", [](Camera* c) { c->R.row(2).setZero(); }, "R is not a rotation"},
      {"scaled", [](Camera* c) { c->R *= 1.01; }, "R is not a rotation"},
      {"reflection", [](Camera* c) { c->R.row(0) *= -1; }, "reflection"},
      {"zero_focal", [](Camera* c) { c->fc.x() = 0; }, "focal length"},
      {"negative_focal", [](Camera* c) { c->fc.y() = -620; }, "focal length"},
      {"huge_focal", [](Camera* c) { c->fc.x() = 1e300; }, "focal length"},
      {"denormal_focal", [](Camera* c) { c->fc.x() = 5e-324; }, "focal length"},
      {"principal_point", [](Camera* c) { c->cc.x() = 1e5; }, "principal point"},
      {"huge_translation", [](Camera* c) { c->T.z() = 1e300; }, "translation"},
  };
  for (const Case& k : cases) {
    Camera c = good;
    k.spoil(&c);
    const std::string path = dir + "/" + k.what + "/C1.cal";
    WriteCalFile(path, c);
    SCOPED_TRACE(k.what);
    ExpectOurError([&] { ReadCalFile(path, 656, 490); }, {path, "camera C1", k.error});
  }
  // Non-finite values never reach the checks: the reader refuses them as numbers.
  const std::string inf = dir + "/inf.cal";
  WriteFileAtomic(inf, "500 500 328 245 0 0 0 0 0 0 1 0 0 0 1 0 0 0 1 0 0 inf\n");
  ExpectOurError([&] { ReadCalFile(inf, 656, 490); }, {inf, "inf"});
  WriteCalFile(dir + "/good.cal", good);
  EXPECT_NO_THROW(ReadCalFile(dir + "/good.cal", 656, 490));
}

// Rewrites camera C1 of a sequence through `spoil`.
void SpoilCamera(const std::string& seq, const std::function<void(Camera*)>& spoil) {
  const std::string path = seq + "/calibration/C1.cal";
  Camera c = ReadCalFile(path, 656, 490);
  spoil(&c);
  WriteCalFile(path, c);
}

TEST(SequenceInput, CameraFacingAwayFromTheSubjectIsRefused) {
  const std::string seq = WalkCopy("facing_away");
  // Turned half round about its own y axis: still a rotation, looking the other way.
  SpoilCamera(seq, [](Camera* c) {
    const Eigen::Matrix3d turn = Eigen::Vector3d(-1, 1, -1).asDiagonal();
    c->R = turn * c->R;
    c->T = turn * c->T;
  });
  ExpectOurError([&] { SequenceReader reader(seq); },
                 {seq + "/calibration/C1.cal", "camera C1", "frame 0", "behind the camera"});
  // `mocap check` opens the sequence too, so it refuses before anything is tracked.
  Json m = Json::parse(kManifest);
  m["dataset"]["path"] = seq;
  const std::string manifest = ManifestFile("facing_away", m.dump());
  const Outcome o = Mocap("facing_away", "check " + manifest + kPlugins);
  EXPECT_EQ(o.status, 1) << o.output;
  EXPECT_NE(o.output.find("camera C1"), std::string::npos) << o.output;
}

TEST(SequenceInput, SubjectFarOutsideTheImageIsRefused) {
  const std::string seq = WalkCopy("outside");
  SpoilCamera(seq, [](Camera* c) { c->T.x() += 50000; });  // 50 m to the side
  ExpectOurError([&] { SequenceReader reader(seq); },
                 {seq + "/calibration/C1.cal", "camera C1", "frame 0", "image sizes outside"});
}

// Replaces field `column` (0: the frame number) of data line `line` (1: the first frame) of a
// sequence's CSV.
void SpoilCsv(const std::string& path, int line, int column, const std::string& value) {
  std::vector<std::string> lines;
  {
    std::ifstream in(path);
    for (std::string l; std::getline(in, l);) lines.push_back(l);
  }
  std::string& l = lines.at(line);
  size_t begin = 0;
  for (int c = 0; c < column; ++c) begin = l.find(',', begin) + 1;
  const size_t end = std::min(l.find(',', begin), l.size());
  l.replace(begin, end - begin, value);
  std::string text;
  for (const auto& x : lines) text += x + "\n";
  WriteFileAtomic(path, text);
}

TEST(GroundTruthInput, NonFiniteOrHugeStateIsRefusedWithLineAndColumn) {
  for (const std::string value : {"nan", "inf", "-inf", "1e308"}) {
    SCOPED_TRACE(value);
    const std::string seq = WalkCopy("states");
    const std::string states = seq + "/ground_truth/states.csv";
    SpoilCsv(states, 2, 4, value);
    ExpectOurError([&] { SequenceReader reader(seq); },
                   {states, "line 3 (frame 1)", "column 5 (s3)", value});
  }
}

TEST(GroundTruthInput, NonFiniteOrHugeEndpointIsRefusedWithLineAndColumn) {
  // nan is no error there: it marks an absent endpoint.
  for (const std::string value : {"inf", "-inf", "1e308"}) {
    SCOPED_TRACE(value);
    const std::string seq = WalkCopy("endpoints");
    const std::string endpoints = seq + "/ground_truth/endpoints.csv";
    SpoilCsv(endpoints, 2, 2, value);  // y of endpoint 0
    ExpectOurError([&] { SequenceReader reader(seq); },
                   {endpoints, "line 3 (frame 1)", "column 3 (y0)", value});
  }
}

// ---- mocap report ------------------------------------------------------------------------------

TEST(ReportInput, NullOrTextResultNamesTheFileAndPath) {
  const Json run = {{"name", "r"},
                    {"sequence", "data/walk"},
                    {"config", "c"},
                    {"search", Json::array()},
                    {"samples_per_frame", 100},
                    {"seconds_per_frame", 0.5},
                    {"error_mm", {{"mean", nullptr}, {"std", 1.0}, {"max", 2.0}}},
                    {"relative_error_mm", {{"mean", 1.0}, {"std", 1.0}, {"max", 2.0}}}};
  const std::string out = testing::FreshDir("hostile_report");
  WriteFileAtomic(out + "/summary.json",
                  Json{{"experiment", "x"}, {"runs", Json::array({run})}}.dump());
  Outcome o = Mocap("report", "report " + out);
  EXPECT_EQ(o.status, 1) << o.output;
  EXPECT_NE(o.output.find(out + "/summary.json: /runs/0/error_mm/mean: must be a number, got null"),
            std::string::npos)
      << o.output;
  EXPECT_EQ(o.output.find("json.exception"), std::string::npos) << o.output;

  // An unfinished experiment: the runs' own files.
  fs::remove(out + "/summary.json");
  Json text_run = run;
  text_run["error_mm"]["mean"] = 1.0;
  text_run["seconds_per_frame"] = "slow";
  WriteFileAtomic(out + "/r/run.json", text_run.dump());
  o = Mocap("report_partial", "report " + out);
  EXPECT_EQ(o.status, 1) << o.output;
  EXPECT_NE(o.output.find(out + "/r/run.json: /seconds_per_frame: must be a number"),
            std::string::npos)
      << o.output;
  EXPECT_EQ(o.output.find("json.exception"), std::string::npos) << o.output;
}

// ---- BVH -------------------------------------------------------------------------------------

std::string BvhFile(const std::string& name, const std::string& text) {
  const std::string path = testing::FreshDir("hostile_bvh_" + name) + "/clip.bvh";
  WriteFileAtomic(path, text);
  return path;
}

const char* kBvhHierarchy =
    "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n"
    "  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\nMOTION\n";

TEST(BvhInput, DeepNestingIsRefusedNotACrash) {
  const int depth = 100000;
  std::string text = "HIERARCHY\nROOT j\n{\nOFFSET 0 0 0\nCHANNELS 0\n";
  for (int i = 0; i < depth; ++i) text += "JOINT j\n{\nOFFSET 0 0 0\nCHANNELS 0\n";
  for (int i = 0; i <= depth; ++i) text += "}\n";
  text += "MOTION\nFrames: 1\nFrame Time: 0.01\n\n";
  const std::string path = BvhFile("deep", text);
  ExpectOurError([&] { ReadBvh(path); }, {path + ":", "nested deeper than"});
}

TEST(BvhInput, HugeFrameCountIsRefusedBeforeAllocating) {
  for (const std::string frames : {"2147483647", "3000000000", "1e300"}) {
    SCOPED_TRACE(frames);
    const std::string path =
        BvhFile("frames", kBvhHierarchy + ("Frames: " + frames + "\nFrame Time: 0.01\n0 0 0\n"));
    ExpectOurError([&] { ReadBvh(path); }, {path + ":12:", "Frames: " + frames, "exceeds"});
  }
}

TEST(BvhInput, AbsurdFrameTimeOrValueIsRefused) {
  std::string path =
      BvhFile("frame_time", kBvhHierarchy + std::string("Frames: 1\nFrame Time: 1e-300\n0 0 0\n"));
  ExpectOurError([&] { ReadBvh(path); }, {path + ":13:", "Frame Time"});
  path = BvhFile("value", kBvhHierarchy + std::string("Frames: 1\nFrame Time: 0.01\n0 1e300 0\n"));
  ExpectOurError([&] { ReadBvh(path); }, {path + ":14:", "value 2"});
  path = BvhFile("short", kBvhHierarchy + std::string("Frames: 1\nFrame Time: 0.01\n0 0\n"));
  ExpectOurError([&] { ReadBvh(path); }, {path + ":14:", "expected 3 values"});
}

TEST(BvhInput, ParseBvhTextNamesTheSource) {
  EXPECT_EQ(ParseBvhText(kBvhHierarchy + std::string("Frames: 1\nFrame Time: 0.01\n1 2 3\n"),
                         "fuzz input")
                .frames.size(),
            1u);
  ExpectOurError([] { ParseBvhText("HIERARCHY\nROOT\n", "fuzz input"); }, {"fuzz input:"});
}

// ---- overlays ----------------------------------------------------------------------------------

TEST(OverlayOutput, FailedWriteNamesThePathOnceAndWhy) {
  auto registry = testing::BuildTreeRegistry();
  const Json empty = Json::object();
  auto model = registry->CreateModel("cone_body", ConfigNode(empty, "/o"), "/t");
  auto likelihood = registry->CreateLikelihood("ocm", ConfigNode(empty, "/o"), "/t");
  const SequenceReader seq(testing::SyntheticWalk("hostile_walk", *model, 4));
  testing::Prepare(*likelihood, seq, 0, *model, seq.states()[0]);
  // No file can be made in /proc, whoever runs the test.
  const std::string path = "/proc/mocap_hostile_overlay.png";
  const std::string error =
      ErrorOf([&] { WriteOverlay(path, seq, 0, *model, seq.states()[0], nullptr, *likelihood); });
  EXPECT_EQ(Count(error, path), 1u) << error;
  EXPECT_NE(error.find("cv::imwrite returned false"), std::string::npos) << error;
  EXPECT_NE(error.find("cannot create files in /proc"), std::string::npos) << error;
}

}  // namespace
}  // namespace mocap
