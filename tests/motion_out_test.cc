// `mocap export` and `mocap pose` on a 3-frame result the test makes: the BVH read back by the
// project's reader against the tracked body's kinematics, CSV and TRC parsed back, the overlay
// video decoded, and the drawn joints where the cameras project them.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "mocap/bvh.h"
#include "mocap/c3d.h"
#include "mocap/config.h"
#include "mocap/io.h"
#include "mocap/motion_export.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";
const std::string kPlugins = std::string(" --plugin-dir ") + MOCAP_PLUGIN_DIR;
const std::string kRoot = std::string(MOCAP_BINARY_DIR) + "/test_output/motion_out";

// The tracked body differs from the default (upper arms 300 mm): the export must carry it.
Json ModelOptions() { return {{"upper_arm_length", 300}}; }

Json TinyManifest() {
  Json m = Json::parse(R"({
    "name": "tiny",
    "seed": 4,
    "dataset": {"synthesize": {"frames": 3, "seed": 2}},
    "model": {"type": "cone_body"},
    "likelihood": {"type": "ocm"},
    "search": [{"type": "isa", "options": {"layers": 3, "particles": 20}}],
    "output": {"overlays": 0}
  })");
  m["dataset"]["path"] = kRoot + "_walk";
  m["model"]["options"] = ModelOptions();
  return m;
}

std::vector<std::vector<std::string>> Rows(const std::string& path, char sep) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(ReadFile(path));
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream l(line);
    while (std::getline(l, cell, sep)) cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

class MotionOut : public ::testing::Test {
 protected:
  // The result, made once and shared by the test processes (--wait: one tracks, the others wait
  // and find it complete).
  static std::string Run() {
    fs::create_directories(kRoot);
    const std::string manifest = kRoot + "/manifest.json";
    WriteFileAtomic(manifest, TinyManifest().dump(2));
    const std::string out = kRoot + "/out";
    EXPECT_EQ(testing::Shell(kMocap + " run " + manifest + " --wait -q --out " + out + kPlugins,
                             kRoot + "/run_" + std::to_string(::getpid()) + ".log"),
              0);
    return out + "/tiny";
  }
  static std::shared_ptr<BodyModel> Model() {
    static auto registry = testing::BuildTreeRegistry();
    static const Json options = ModelOptions();
    return registry->CreateModel("cone_body", ConfigNode(options, "/model/options"), "/t");
  }
  // frame -> pose of frames.jsonl.
  static std::vector<std::pair<int, State>> Poses(const std::string& run) {
    std::vector<std::pair<int, State>> poses;
    std::istringstream in(ReadFile(run + "/frames.jsonl"));
    std::string line;
    std::getline(in, line);  // provenance
    while (std::getline(in, line)) {
      const Json r = Json::parse(line);
      const auto v = r["pose"].get<std::vector<double>>();
      poses.push_back({r["frame"].get<int>(), Eigen::Map<const State>(v.data(), v.size())});
    }
    return poses;
  }
  static std::string Log(const std::string& dir) { return ReadFile(dir + "/log"); }
};

TEST_F(MotionOut, ExportedBvhCsvTrcAndVideoHoldTheTrackedMotion) {
  const std::string run = Run();
  const std::string out = testing::FreshDir("motion_out_export");
  ASSERT_EQ(testing::Shell(kMocap + " export " + run + " --out " + out + kPlugins, out + "/log"), 0)
      << Log(out);
  const auto model = Model();
  const auto poses = Poses(run);
  ASSERT_EQ(poses.size(), 3u);

  // BVH: the project's reader with its default convention (mm, y up) against the body model.
  const BvhClip clip = ReadBvh(out + "/tiny.bvh");
  ASSERT_EQ(clip.frames.size(), 3u);
  EXPECT_DOUBLE_EQ(clip.fps(), SequenceReader(kRoot + "_walk").header().fps);
  EXPECT_NEAR(clip.joints[clip.JointIndex("left_lower_arm")].offset.y(), -300, 1e-6);
  double worst = 0;
  for (size_t k = 0; k < poses.size(); ++k) {
    const auto bvh = BvhGlobalTransforms(clip, static_cast<double>(k), BvhFrameConvention());
    const auto fk = model->ForwardKinematics(poses[k].second);
    for (size_t i = 0; i < model->links().size(); ++i) {
      const int j = clip.JointIndex(model->links()[i].name);
      ASSERT_GE(j, 0) << model->links()[i].name;
      worst = std::max(worst, (bvh[j].translation() - fk[i].translation()).norm());
    }
    const Endpoints read = BvhEndpoints(clip, static_cast<double>(k), BvhFrameConvention(),
                                        BvhTextEndpointMap(*model));
    const Endpoints truth = model->ComputeEndpoints(poses[k].second);
    for (int e = 0; e < kNumEndpoints; ++e) {
      worst = std::max(worst, (read.col(e) - truth.col(e)).norm());
    }
  }
  EXPECT_LT(worst, 1.0);
  std::cout << "BVH read back: worst joint/endpoint distance " << worst << " mm\n";

  // CSV: a header and one row per frame; the joints and endpoints in mm.
  const auto csv = Rows(out + "/tiny_joints.csv", ',');
  ASSERT_EQ(csv.size(), 4u);
  EXPECT_EQ(csv[0][2], "thorax_x_mm");
  EXPECT_EQ(csv[0].size(), 2u + 3 * (kNumJoints + kNumEndpoints));
  for (size_t k = 0; k < poses.size(); ++k) {
    EXPECT_EQ(std::stoi(csv[k + 1][0]), poses[k].first);
    const Endpoints e = model->ComputeEndpoints(poses[k].second);
    const auto joints = VirtualJoints(e);
    for (int j = 0; j < kNumJoints; ++j) {
      for (int a = 0; a < 3; ++a)
        EXPECT_NEAR(std::stod(csv[k + 1][2 + 3 * j + a]), joints[j][a], 5e-4);
    }
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(std::stod(csv[k + 1][2 + 3 * (kNumJoints + kHeadDistal) + a]), e(a, kHeadDistal),
                  5e-4);
    }
  }

  // TRC: the header's counts and the markers.
  const auto trc = Rows(out + "/tiny.trc", '\t');
  ASSERT_EQ(trc.size(), 6u + 3);
  EXPECT_EQ(trc[0][0], "PathFileType");
  EXPECT_EQ(std::stoi(trc[2][2]), 3);
  EXPECT_EQ(std::stoi(trc[2][3]), kNumJoints);
  EXPECT_EQ(trc[3][2], "thorax");
  EXPECT_EQ(trc[3][2 + 3 * 14], "head");
  const auto pelvis = VirtualJoints(model->ComputeEndpoints(poses[2].second))[1];
  EXPECT_NEAR(std::stod(trc[8][5]), pelvis.y(), 5e-4);
  EXPECT_NEAR(std::stod(trc[8][6]), pelvis.z(), 5e-4);
  EXPECT_NEAR(std::stod(trc[8][7]), pelvis.x(), 5e-4);

  // The video: every frame decodes, as the 2 x 2 mosaic of the 656 x 490 views.
  cv::VideoCapture video(out + "/tiny_overlay.avi");
  ASSERT_TRUE(video.isOpened());
  int decoded = 0;
  for (cv::Mat frame; video.read(frame); ++decoded) {
    EXPECT_EQ(frame.cols, 2 * 656);
    EXPECT_EQ(frame.rows, 2 * 490);
  }
  EXPECT_EQ(decoded, 3);
  // The C3D: the 15 joints of every frame, at the sequence's rate.
  const C3dData c3d = ReadC3d(out + "/tiny.c3d");
  ASSERT_EQ(c3d.frames.size(), 3u);
  ASSERT_EQ(c3d.PointCount(), kNumJoints);
  EXPECT_LT((c3d.frames[2].col(1) - pelvis).norm(), 1e-3);
  // Nothing but the five files and export's record of them (no temporaries left).
  int files = 0;
  for (const auto& f : fs::directory_iterator(out)) files += f.path().filename() != "log";
  EXPECT_EQ(files, 6);
  EXPECT_EQ(ReadFile(out + "/.mocap_export"),
            "tiny.bvh\ntiny.c3d\ntiny.trc\ntiny_joints.csv\ntiny_overlay.avi\n");
}

TEST_F(MotionOut, AnUnreadableFrameNamesItAndLeavesNoVideo) {
  const std::string run = Run();
  const std::string out = testing::FreshDir("motion_out_export_broken");
  // The same run over a copy of its sequence where one camera's picture of frame 1 is not an
  // image (a missing one is refused when the sequence opens, before anything is written).
  const std::string seq = out + "/seq";
  fs::copy(kRoot + "_walk", seq, fs::copy_options::recursive);
  const std::string missing = SequenceWriter::ImagePath(seq, "C2", 1, "png");
  WriteFileAtomic(missing, "not a PNG");
  Json record = Json::parse(ReadFile(run + "/run.json"));
  record["sequence"] = seq;
  fs::create_directories(out + "/run");
  WriteFileAtomic(out + "/run/run.json", record.dump(2));
  fs::copy_file(run + "/frames.jsonl", out + "/run/frames.jsonl");
  EXPECT_EQ(testing::Shell(
                kMocap + " export " + out + "/run --formats video --out " + out + "/x" + kPlugins,
                out + "/log"),
            1);
  const std::string log = Log(out);
  EXPECT_NE(log.find(out + "/x/tiny_overlay.avi"), std::string::npos) << log;
  EXPECT_NE(log.find(missing), std::string::npos) << log;
  // Neither the video nor its temporary.
  EXPECT_TRUE(!fs::exists(out + "/x") || fs::is_empty(out + "/x"));
}

TEST_F(MotionOut, ExportOfAResultsFolderTakesEveryRunAndFormatsChoose) {
  const std::string run = Run();
  const std::string out = testing::FreshDir("motion_out_export_folder");
  ASSERT_EQ(testing::Shell(kMocap + " export " + fs::path(run).parent_path().string() +
                               " --formats csv,trc --out " + out + kPlugins,
                           out + "/log"),
            0)
      << Log(out);
  EXPECT_TRUE(fs::exists(out + "/tiny_joints.csv"));
  EXPECT_TRUE(fs::exists(out + "/tiny.trc"));
  EXPECT_FALSE(fs::exists(out + "/tiny.bvh"));
  EXPECT_FALSE(fs::exists(out + "/tiny_overlay.avi"));
}

// Export replaces what it wrote itself (a second export into the same folder), never a file of
// the user's: one such name refuses the whole export before anything is written.
TEST_F(MotionOut, ExportNeverReplacesAFileItDidNotWrite) {
  const std::string run = Run();
  const std::string out = testing::FreshDir("motion_out_export_mine");
  WriteFileAtomic(out + "/tiny_joints.csv", "mine\n");
  const std::string command =
      kMocap + " export " + run + " --formats csv,trc --out " + out + kPlugins;
  EXPECT_NE(testing::Shell(command, out + "/log"), 0);
  EXPECT_NE(Log(out).find(out + "/tiny_joints.csv: exists and was not written by mocap export"),
            std::string::npos)
      << Log(out);
  EXPECT_EQ(ReadFile(out + "/tiny_joints.csv"), "mine\n");
  EXPECT_FALSE(fs::exists(out + "/tiny.trc"));
  fs::remove(out + "/tiny_joints.csv");
  ASSERT_EQ(testing::Shell(command, out + "/log"), 0) << Log(out);
  ASSERT_EQ(testing::Shell(command, out + "/log"), 0) << Log(out);  // its own files again
  EXPECT_NE(ReadFile(out + "/tiny_joints.csv"), "mine\n");
  EXPECT_EQ(ReadFile(out + "/.mocap_export"), "tiny.trc\ntiny_joints.csv\n");
}

// A run made with relative paths (its dataset) exports from another directory: run.json records
// the directory the run saw them from.
TEST_F(MotionOut, ARunWithRelativePathsExportsFromAnotherDirectory) {
  const std::string dir = testing::FreshDir("motion_out_relative");
  fs::create_directories(dir + "/project");
  fs::create_directories(dir + "/elsewhere");
  Json m = TinyManifest();
  m["dataset"]["path"] = "data/walk";  // relative to the project folder
  WriteFileAtomic(dir + "/project/manifest.json", m.dump(2));
  ASSERT_EQ(testing::Shell("cd " + dir + "/project && " + kMocap +
                               " run manifest.json -q --out results" + kPlugins,
                           dir + "/run.log"),
            0)
      << ReadFile(dir + "/run.log");
  const Json run = Json::parse(ReadFile(dir + "/project/results/tiny/run.json"));
  EXPECT_EQ(run["sequence"], "data/walk");
  EXPECT_TRUE(fs::equivalent(run["cwd"].get<std::string>(), dir + "/project"));
  ASSERT_EQ(
      testing::Shell("cd " + dir + "/elsewhere && " + kMocap +
                         " export ../project/results/tiny --formats bvh,video --out out" + kPlugins,
                     dir + "/export.log"),
      0)
      << ReadFile(dir + "/export.log");
  EXPECT_TRUE(fs::exists(dir + "/elsewhere/out/tiny.bvh"));
  EXPECT_GT(fs::file_size(dir + "/elsewhere/out/tiny_overlay.avi"), 0u);  // the images were read
  EXPECT_FALSE(fs::exists(dir + "/elsewhere/data"));
}

// Each camera's picture has the joints drawn where the camera projects them.
void ExpectJointsDrawn(const std::string& dir, int frame, const SequenceReader& seq,
                       const BodyModel& model, const State& x, const std::vector<int>& joints) {
  const auto positions = VirtualJoints(model.ComputeEndpoints(x));
  char name[16];
  std::snprintf(name, sizeof(name), "%05d", frame);
  int checked = 0;
  for (const Camera& cam : seq.cameras()) {
    const std::string path = dir + "/pose_" + name + "_" + cam.name + ".png";
    const cv::Mat img = cv::imread(path);
    ASSERT_FALSE(img.empty()) << path;
    EXPECT_EQ(img.cols, cam.width);
    EXPECT_EQ(img.rows, cam.height);
    for (int j : joints) {
      Eigen::Vector2d uv;
      ASSERT_TRUE(cam.Project(positions[j], &uv));
      if (!cam.Inside(uv)) continue;
      ++checked;
      const cv::Vec3b drawn = img.at<cv::Vec3b>(cvRound(uv.y()), cvRound(uv.x()));
      EXPECT_EQ(drawn, cv::Vec3b(0, 255, 255))
          << path << " " << JointName(j) << " at " << uv.x() << ", " << uv.y();
    }
  }
  // Most joints are in view of most cameras: the check is not empty.
  EXPECT_GE(checked, static_cast<int>(joints.size() * seq.cameras().size()) / 2);
}

TEST_F(MotionOut, PoseOfAResultFrameDrawsEveryView) {
  const std::string run = Run();
  const std::string out = testing::FreshDir("motion_out_pose");
  ASSERT_EQ(
      testing::Shell(kMocap + " pose " + run + " --frame 1 --out " + out + kPlugins, out + "/log"),
      0)
      << Log(out);
  const SequenceReader seq(kRoot + "_walk");
  const auto poses = Poses(run);
  ExpectJointsDrawn(out, 1, seq, *Model(), poses[1].second, {0, 1, 6, 7, 12, 13, 14});
  // The mosaic: the views two across.
  ASSERT_EQ(testing::Shell(kMocap + " pose " + run + " --frame 2 --mosaic --out " + out + kPlugins,
                           out + "/log"),
            0)
      << Log(out);
  const cv::Mat mosaic = cv::imread(out + "/pose_00002.png");
  EXPECT_EQ(mosaic.cols, 2 * 656);
  EXPECT_EQ(mosaic.rows, 2 * 490);
  // A frame the run did not track has no estimate.
  EXPECT_EQ(
      testing::Shell(kMocap + " pose " + run + " --frame 7 --out " + out + kPlugins, out + "/log"),
      1);
  EXPECT_NE(Log(out).find("frame 7 was not tracked"), std::string::npos) << Log(out);
}

TEST_F(MotionOut, PoseOfAGivenStateNamedJointsInDegreesOrACsvRow) {
  Run();  // the sequence exists
  const std::string out = testing::FreshDir("motion_out_pose_state");
  const SequenceReader seq(kRoot + "_walk");
  const auto model = Model();
  // Named joints: the true torso position, the left arm raised forward by 90 degrees.
  State x = model->DefaultPose();
  const State truth = seq.states()[0];
  for (int i = 0; i < 6; ++i) x[i] = truth[i];
  const int arm = model->links()[model->LinkIndex("left_upper_arm")].dof_offset;
  x[arm] = 0;
  x[arm + 1] = M_PI / 2;
  x[arm + 2] = 0;
  const double deg = 180 / M_PI;
  Json joints = {
      {"torso", {truth[0], truth[1], truth[2], truth[3] * deg, truth[4] * deg, truth[5] * deg}},
      {"left_upper_arm", {0, 90, 0}}};
  WriteFileAtomic(out + "/state.json", Json{{"joints", joints}}.dump());
  ASSERT_EQ(testing::Shell(kMocap + " pose " + kRoot + "/manifest.json --frame 0 --state " + out +
                               "/state.json --out " + out + kPlugins,
                           out + "/log"),
            0)
      << Log(out);
  ExpectJointsDrawn(out, 0, seq, *model, x, {1, 4, 6, 14});

  // A CSV row of numbers: the true state moved 150 mm along x.
  State moved = truth;
  moved[0] += 150;
  std::ostringstream row;
  for (int i = 0; i < moved.size(); ++i) row << (i ? "," : "") << std::setprecision(17) << moved[i];
  const std::string csv_out = out + "/csv";
  WriteFileAtomic(out + "/state.csv", row.str() + "\n");
  ASSERT_EQ(testing::Shell(kMocap + " pose " + kRoot + "/manifest.json --frame 0 --state " + out +
                               "/state.csv --out " + csv_out + kPlugins,
                           out + "/log"),
            0)
      << Log(out);
  ExpectJointsDrawn(csv_out, 0, seq, *model, moved, {0, 1, 6, 7, 12, 13, 14});

  // A link the model lacks is named.
  WriteFileAtomic(out + "/bad.json", R"({"joints": {"tail": [1]}})");
  EXPECT_EQ(testing::Shell(kMocap + " pose " + kRoot + "/manifest.json --state " + out +
                               "/bad.json --out " + out + kPlugins,
                           out + "/log"),
            1);
  EXPECT_NE(Log(out).find("joints/tail: the model has no such link"), std::string::npos)
      << Log(out);
}

TEST_F(MotionOut, HelpAndClearErrors) {
  const std::string out = testing::FreshDir("motion_out_errors");
  EXPECT_EQ(testing::Shell(kMocap + " export --help", out + "/log"), 0);
  EXPECT_NE(Log(out).find("usage: mocap export RESULT"), std::string::npos) << Log(out);
  EXPECT_NE(Log(out).find("--formats"), std::string::npos);
  EXPECT_EQ(testing::Shell(kMocap + " pose --help", out + "/log"), 0);
  EXPECT_NE(Log(out).find("usage: mocap pose"), std::string::npos) << Log(out);
  EXPECT_NE(Log(out).find("--mosaic"), std::string::npos);
  // A folder with no run in it.
  fs::create_directories(out + "/empty");
  EXPECT_EQ(testing::Shell(kMocap + " export " + out + "/empty --out " + out + "/x" + kPlugins,
                           out + "/log"),
            1);
  EXPECT_NE(Log(out).find(out + "/empty: neither a run folder"), std::string::npos) << Log(out);
  EXPECT_EQ(testing::Shell(
                kMocap + " export " + out + " --formats bvh,fbx --out " + out + "/x" + kPlugins,
                out + "/log"),
            2);
  EXPECT_NE(Log(out).find("unknown format \"fbx\""), std::string::npos) << Log(out);
  // A broken frames.jsonl is named with its line.
  fs::create_directories(out + "/broken");
  const std::string run = Run();
  fs::copy_file(run + "/run.json", out + "/broken/run.json");
  std::string frames = ReadFile(run + "/frames.jsonl");
  frames.replace(frames.find("\"pose\":["), 8, "\"pose\":[\"x\",");
  WriteFileAtomic(out + "/broken/frames.jsonl", frames);
  EXPECT_EQ(testing::Shell(kMocap + " export " + out + "/broken --out " + out + "/x" + kPlugins,
                           out + "/log"),
            1);
  EXPECT_NE(Log(out).find(out + "/broken/frames.jsonl:2:"), std::string::npos) << Log(out);
}

}  // namespace
}  // namespace mocap
