// HumanEva end to end: a synthetic sequence written in HumanEva's own layout (cameras as .cal,
// PNG folders with per-camera lead frames, .ofs sync files, a C3D of virtual markers) reads back
// as the same sequence, tracks for 3 frames through `mocap run`, and scores the same error as
// the same sequence in the project's own layout; `mocap check` names what is missing.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/videoio.hpp>

#include "mocap/config.h"
#include "mocap/humaneva.h"
#include "mocap/ik.h"
#include "mocap/io.h"
#include "mocap/sequence.h"
#include "mocap/synth.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";
const std::string kPlugins = std::string(" --plugin-dir ") + MOCAP_PLUGIN_DIR;
// The child processes must not see a HumanEva copy of the user's.
const std::string kNoRoot = std::string("env -u ") + humaneva::kRootVariable + " ";

struct Fixture {
  std::string synth, ours, root;
  std::vector<Endpoints> expected;  // what the official conversion gives back from the markers
};

// Made per test (ctest runs the tests in parallel processes, so each has its own folder): a
// 3-frame synthetic walk, its HumanEva copy (S2 Combo_1, HumanEva-II:
// 4 cameras; lead frames 0, 1, 2, 3) and its copy in our layout with the endpoints that the
// HumanEva conversion must give (see WriteHumanEvaCopy) and no states, so that both runs start
// from the same inverse kinematics.
Fixture Data(const std::string& name) {
  Fixture d;
  {
    const std::string dir = testing::FreshDir("humaneva_data_" + name);
    d.synth = dir + "/synth";
    d.ours = dir + "/ours";
    d.root = dir + "/HumanEva";
    auto registry = testing::BuildTreeRegistry();
    const Json empty = Json::object();
    auto model = registry->CreateModel("cone_body", ConfigNode(empty, "/o"), "/t");
    SynthOptions o;
    o.frames = 3;
    o.seed = 2;
    SynthesizeInPlace(*model, o, d.synth, nullptr);
    const SequenceReader synth(d.synth);
    d.expected = humaneva::WriteHumanEvaCopy(synth, {d.root, "S2", "Combo", 1}, {0, 1, 2, 3});
    SequenceHeader h = synth.header();
    h.name = "ours";
    // The HumanEva reader measures the subject from its ground truth; so does this copy.
    const BodyDimensions dims = FitDimensions(d.expected, BodyDimensions());
    h.extra["subject_dimensions"] = dims.MeasuredToJson();
    SequenceWriter w(d.ours, h, synth.cameras());
    for (int c = 0; c < 4; ++c) {
      w.WriteBackground(c, synth.Background(c));
      for (int k = 0; k < 3; ++k) w.WriteImage(k, c, synth.Image(k, c));
    }
    w.SetGroundTruth(d.expected, {});
    w.Finish();
  }
  return d;
}

Json Manifest() {
  return Json::parse(R"({
    "name": "he",
    "seed": 4,
    "dataset": {"path": "unused"},
    "model": {"type": "cone_body"},
    "likelihood": {"type": "ocm"},
    "search": [{"type": "isa", "options": {"layers": 4, "particles": 30}}],
    "prediction": {"type": "constant_velocity"},
    "output": {"overlays": 0}
  })");
}

Json HumanEvaManifest() {
  Json m = Manifest();
  m["dataset"] = {
      {"humaneva", {{"subject", "S2"}, {"action", "Combo"}, {"trial", 1}, {"frames", {1, 3}}}}};
  return m;
}

struct Outcome {
  int status;
  std::string log;
};

Outcome Mocap(const std::string& command, const Json& manifest, const std::string& name,
              const std::string& extra = "", const std::string& env = kNoRoot) {
  const std::string dir = testing::FreshDir("humaneva_" + name);
  WriteFileAtomic(dir + "/m.json", manifest.dump(2));
  const int status =
      testing::Shell(env + kMocap + " " + command + " " + dir + "/m.json" + kPlugins +
                         (command == "run" ? " -q --out " + dir + "/out" : "") + extra,
                     dir + "/log");
  return {status, ReadFile(dir + "/log")};
}

TEST(HumanEvaReader, ASyntheticCopyReadsBackAsTheSameSequence) {
  const Fixture d = Data("read");
  humaneva::Options o;
  o.trial = {d.root, "S2", "Combo", 1};
  const SequenceReader he = humaneva::OpenSequence(o);
  const SequenceReader synth(d.synth);
  EXPECT_EQ(he.header().frame_count, 3);
  EXPECT_EQ(he.header().camera_names, (std::vector<std::string>{"C1", "C2", "C3", "C4"}));
  EXPECT_EQ(he.header().extra["humaneva"]["version"], "HumanEvaII");
  EXPECT_EQ(he.header().extra["humaneva"]["image_offsets"]["C4"], 4);  // lead 3 + 1
  for (int c = 0; c < 4; ++c) {
    EXPECT_EQ(he.cameras()[c].R, synth.cameras()[c].R);
    EXPECT_EQ(he.cameras()[c].fc, synth.cameras()[c].fc);
    EXPECT_EQ(cv::norm(he.Background(c), synth.Background(c), cv::NORM_INF), 0);
    // The sync skips each camera's lead frames: frame k is the synthetic frame k.
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(cv::norm(he.Image(k, c), synth.Image(k, c), cv::NORM_INF), 0)
          << "camera " << c << " frame " << k;
    }
  }
  ASSERT_EQ(he.endpoints().size(), 3u);
  EXPECT_TRUE(he.states().empty());
  for (int k = 0; k < 3; ++k) {
    // float32 markers: well under a micrometre per metre, a little more through the axes.
    EXPECT_LT((he.endpoints()[k] - d.expected[k]).cwiseAbs().maxCoeff(), 2e-3) << "frame " << k;
    // Everything but the two endpoints the conversion fixes is the synthetic truth.
    for (int e = 0; e < kNumEndpoints; ++e) {
      if (e == kTorsoProximal || e == kHeadDistal || e == kLeftUpperLegDistal ||
          e == kRightUpperLegDistal || e == kLeftUpperArmDistal || e == kRightUpperArmDistal) {
        continue;  // the upper distal ends are put at the joint (equal in the synthetic body)
      }
      EXPECT_LT((he.endpoints()[k].col(e) - synth.endpoints()[k].col(e)).norm(), 2e-3)
          << EndpointName(e);
    }
  }
  // The subject is measured from the ground truth: the head is 316.103 mm long whatever the
  // body's head, and so is the model's.
  EXPECT_NEAR(he.header().extra["subject_dimensions"]["head_length"].get<double>(), 316.103, 1e-3);
  // Ground truth from a CSV instead: the same endpoints, exactly (%.17g).
  {
    std::string csv = "frame";
    for (int v = 0; v < 60; ++v) csv += ",v" + std::to_string(v);
    csv += "\n";
    char number[32];
    for (int k = 0; k < 3; ++k) {
      csv += std::to_string(k + 1);
      for (int v = 0; v < 60; ++v) {
        std::snprintf(number, sizeof(number), ",%.17g", d.expected[k](v));
        csv += number;
      }
      csv += "\n";
    }
    WriteFileAtomic(d.root + "/truth.csv", csv);
    humaneva::Options with_csv = o;
    with_csv.ground_truth_csv = d.root + "/truth.csv";
    const SequenceReader from_csv = humaneva::OpenSequence(with_csv);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(from_csv.endpoints()[k], d.expected[k]);
  }
  // The head is 316.103 mm long whatever the body's head.
  EXPECT_NEAR((he.endpoints()[0].col(kHeadDistal) - he.endpoints()[0].col(kHeadProximal)).norm(),
              316.103, 1e-3);
}

TEST(HumanEvaReader, ThreeFrameRunGivesTheSameErrorAsOurFormat) {
  const Fixture d = Data("run");
  Json ours = Manifest();
  ours["dataset"] = {{"path", d.ours}};
  const Outcome a = Mocap("run", ours, "run_ours");
  ASSERT_EQ(a.status, 0) << a.log;
  const Outcome b =
      Mocap("run", HumanEvaManifest(), "run_he", " --set /dataset/humaneva/root=" + d.root);
  ASSERT_EQ(b.status, 0) << b.log;
  const Json ra = Json::parse(
      ReadFile(std::string(MOCAP_BINARY_DIR) + "/test_output/humaneva_run_ours/out/summary.json"));
  const Json rb = Json::parse(
      ReadFile(std::string(MOCAP_BINARY_DIR) + "/test_output/humaneva_run_he/out/summary.json"));
  const Json& x = ra["runs"][0];
  const Json& y = rb["runs"][0];
  EXPECT_EQ(y["frames"], 3);
  EXPECT_EQ(y["sequence"], d.root + "/S2/S2_Combo_1_f1-3");
  const double ea = x["error_mm"]["mean"].get<double>(), eb = y["error_mm"]["mean"].get<double>();
  std::cout << "error through our layout " << ea << " mm, through HumanEva's " << eb << " mm\n";
  EXPECT_GT(ea, 0.0);
  EXPECT_LT(ea, 150.0);
  EXPECT_NEAR(ea, eb, 0.05);
  EXPECT_NEAR(x["relative_error_mm"]["mean"].get<double>(),
              y["relative_error_mm"]["mean"].get<double>(), 0.05);
  EXPECT_EQ(x["error_mm"]["frames"], 3);
  EXPECT_EQ(y["error_mm"]["frames"], 3);
  // The official XML beside the run: dataset frames 1-3, error.m's error per frame (equal to
  // the project's metric here, where no pair error is exactly 0).
  const std::string xml =
      ReadFile(std::string(MOCAP_BINARY_DIR) + "/test_output/humaneva_run_he/out/he/humaneva.xml");
  EXPECT_NE(xml.find("SubjectName=\"S2\" ActionType=\"Combo\" Trial=\"1\" FrameStart=\"1\" "
                     "FrameEnd=\"3\""),
            std::string::npos)
      << xml.substr(0, 400);
  EXPECT_NE(xml.find("<Number>3</Number>"), std::string::npos);
  double sum = 0;
  int n = 0;
  for (size_t at = xml.find("<Error>"); at != std::string::npos; at = xml.find("<Error>", at + 1)) {
    sum += std::stod(xml.substr(at + 7));
    ++n;
  }
  EXPECT_EQ(n, 3);
  EXPECT_NEAR(sum / n, eb, 1e-3);
  // The same through MOCAP_HUMANEVA_ROOT instead of --set.
  const Outcome c = Mocap("check", HumanEvaManifest(), "env_root", "",
                          std::string(humaneva::kRootVariable) + "=" + d.root + " ");
  EXPECT_EQ(c.status, 0) << c.log;
}

TEST(HumanEvaReader, CheckSaysWhatIsMissing) {
  const Fixture d = Data("check");
  auto check = [&](const Json& m, const std::string& name, const std::string& set) {
    return Mocap("check", m, name, set.empty() ? "" : " --set /dataset/humaneva/root=" + set);
  };
  Outcome o = check(HumanEvaManifest(), "no_root", "");
  EXPECT_EQ(o.status, 1);
  EXPECT_NE(o.log.find("/dataset/humaneva/root: not set"), std::string::npos) << o.log;
  o = check(HumanEvaManifest(), "bad_root", d.root + "/nowhere");
  EXPECT_EQ(o.status, 1);
  EXPECT_NE(o.log.find(d.root + "/nowhere: HumanEva root does not exist"), std::string::npos)
      << o.log;
  Json s3 = HumanEvaManifest();
  s3["dataset"]["humaneva"]["subject"] = "S3";
  o = check(s3, "no_subject", d.root);
  EXPECT_EQ(o.status, 1);
  EXPECT_NE(o.log.find(d.root + "/S3: missing: no subject S3"), std::string::npos) << o.log;
  Json too_long = HumanEvaManifest();
  too_long["dataset"]["humaneva"]["frames"] = {1, 9};
  o = check(too_long, "too_long", d.root);
  EXPECT_EQ(o.status, 1);
  EXPECT_NE(o.log.find("/dataset/humaneva/frames: frames 1..9 pass the 3 synchronised frames"),
            std::string::npos)
      << o.log;
  Json camera = HumanEvaManifest();
  camera["dataset"]["humaneva"]["cameras"] = {"C1", "BW1"};
  o = check(camera, "camera", d.root);
  EXPECT_EQ(o.status, 1);
  EXPECT_NE(o.log.find("no camera BW1 in HumanEva-II"), std::string::npos) << o.log;
  // Test data comes without mocap: the run cannot start or score, and says which file is absent.
  const std::string no_mocap = testing::FreshDir("humaneva_copy_without_mocap") + "/HumanEva";
  fs::copy(d.root, no_mocap, fs::copy_options::recursive);
  fs::remove(no_mocap + "/S2/Mocap_Data/Combo_1.c3d");
  o = check(HumanEvaManifest(), "no_mocap", no_mocap);
  EXPECT_EQ(o.status, 1);
  EXPECT_NE(o.log.find("Combo_1.c3d is absent from Mocap_Data"), std::string::npos) << o.log;
  // A marker missing at frame 1's mocap row (3): the frame is invalid, nothing to start from.
  const std::string gap = testing::FreshDir("humaneva_copy_with_gap") + "/HumanEva";
  fs::copy(d.root, gap, fs::copy_options::recursive);
  const std::string c3d_path = gap + "/S2/Mocap_Data/Combo_1.c3d";
  C3dData c3d = ReadC3d(c3d_path);
  c3d.frames[2].col(c3d.LabelIndex("LTOE")).setConstant(std::nan(""));
  WriteC3d(c3d_path, c3d, C3dWriteOptions());
  o = check(HumanEvaManifest(), "gap", gap);
  EXPECT_EQ(o.status, 1);
  EXPECT_NE(o.log.find("frame 0 (HumanEva frame 1) (the first tracked) has no complete ground"),
            std::string::npos)
      << o.log;
  Json second = HumanEvaManifest();
  second["dataset"]["humaneva"]["frames"] = {2, 3};
  EXPECT_EQ(check(second, "gap_second", gap).status, 0);
  EXPECT_EQ(check(HumanEvaManifest(), "ok", d.root).status, 0);
}

// HumanEva-I: 7 streams, and a camera whose frames come as an .avi instead of a folder (MJPG,
// OpenCV's own codec, so lossy: the frames must match closely and in order, not exactly).
TEST(HumanEvaReader, HumanEvaOneWithAVideo) {
  const std::string dir = testing::FreshDir("humaneva_avi");
  auto registry = testing::BuildTreeRegistry();
  const Json empty = Json::object();
  auto model = registry->CreateModel("cone_body", ConfigNode(empty, "/o"), "/t");
  SynthOptions o;
  o.frames = 3;
  o.cameras = 7;
  o.seed = 6;
  SynthesizeInPlace(*model, o, dir + "/synth", nullptr);
  const SequenceReader synth(dir + "/synth");
  const humaneva::Trial t{dir + "/HumanEva", "S1", "Walking", 1};
  humaneva::WriteHumanEvaCopy(synth, t, {2, 0, 1, 0, 0, 0, 0});
  // C1's 2 lead frames and 3 frames as a video; its folder goes.
  {
    cv::VideoWriter video(t.VideoPath("C1"), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 60,
                          cv::Size(synth.header().width, synth.header().height));
    ASSERT_TRUE(video.isOpened()) << "OpenCV cannot write MJPG .avi here";
    for (int k : {0, 0, 0, 1, 2}) video.write(synth.Image(k, 0));
  }
  fs::remove_all(t.ImageFolder("C1"));
  humaneva::Options ho;
  ho.trial = t;
  const SequenceReader he = humaneva::OpenSequence(ho);
  EXPECT_EQ(he.header().extra["humaneva"]["version"], "HumanEvaI");
  EXPECT_EQ(he.header().camera_names,
            (std::vector<std::string>{"C1", "C2", "C3", "BW1", "BW2", "BW3", "BW4"}));
  EXPECT_EQ(he.header().frame_count, 3);
  // Out of order on purpose: the reader seeks. Each video frame is nearest to its own synthetic
  // frame (consecutive frames differ by motion and sensor noise; MJPG adds its own error).
  for (int k : {2, 0, 1}) {
    const cv::Mat got = he.Image(k, 0);
    int nearest = -1;
    double best = 1e30;
    for (int other = 0; other < 3; ++other) {
      const double d = cv::norm(got, synth.Image(other, 0), cv::NORM_L1) / got.total();
      std::cout << "video frame " << k << " vs synthetic frame " << other << ": " << d
                << " grey levels per pixel\n";
      if (d < best) {
        best = d;
        nearest = other;
      }
    }
    EXPECT_EQ(nearest, k);
    EXPECT_LT(best, 12.0) << "frame " << k;
    EXPECT_EQ(cv::norm(he.Image(k, 1), synth.Image(k, 1), cv::NORM_INF), 0);
  }
}

}  // namespace
}  // namespace mocap
