// Issue 14's end-to-end acceptance on a recording the test writes itself: a synthesized walk
// written out as MJPG videos (and videos of the empty room) with an OpenCV YAML calibration in
// metres, in a world whose z axis points into the floor and whose origin lies on the floor away
// from the person; imported, initialised automatically from the silhouettes, tracked; its error
// against the known truth compared with the same walk tracked from the true start.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/core/persistence.hpp>
#include <opencv2/videoio.hpp>

#include "mocap/config.h"
#include "mocap/io.h"
#include "mocap/metric.h"
#include "mocap/sequence.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";
const std::string kPlugins = std::string(" --plugin-dir ") + MOCAP_PLUGIN_DIR;
constexpr int kFrames = 12;

Json Manifest(const std::string& data, const std::string& out, int seed) {
  return Json::parse(R"({
    "name": "recording",
    "seed": )" + std::to_string(seed) +
                     R"(,
    "dataset": {"path": ")" +
                     data + R"("},
    "model": {"type": "cone_body"},
    "likelihood": {"type": "ocm"},
    "search": [{"type": "isa", "options": {"layers": 12, "particles": 200, "init_joint_rad": 0.05,
                "init_global_rad": 0.03, "init_translation_mm": 20}}],
    "prediction": {"type": "constant_velocity"},
    "output": {"dir": ")" +
                     out +
                     R"(", "overlays": 0}
  })");
}

void WriteVideo(const std::string& path, const std::vector<cv::Mat>& frames) {
  cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 60, frames[0].size());
  ASSERT_TRUE(w.isOpened()) << path;
  w.set(cv::VIDEOWRITER_PROP_QUALITY, 100);
  for (const cv::Mat& f : frames) w.write(f);
}

TEST(RecordingEndToEnd, ImportedAndInitialisedAutomaticallyItTracksAsFromTheTruth) {
  const std::string dir = testing::FreshDir("recording");
  auto registry = testing::BuildTreeRegistry();
  const Json empty = Json::object();
  auto model = registry->CreateModel("cone_body", ConfigNode(empty, "/o"), "/t");
  // MOCAP_RECORDING_SYNTH_SEED and MOCAP_RECORDING_SEED (the tracker's) re-measure the same
  // comparison on other sequences and seeds (docs/method.md §5f lists what they gave).
  const char* synth_seed = std::getenv("MOCAP_RECORDING_SYNTH_SEED");
  const char* run_seed = std::getenv("MOCAP_RECORDING_SEED");
  SynthOptions so;
  so.frames = kFrames;
  so.seed = synth_seed ? std::atoi(synth_seed) : 8;
  const std::string synth = dir + "/synth";
  SynthesizeInPlace(*model, so, synth, nullptr, {}, [] { return false; });
  const SequenceReader truth(synth);

  // The recording's world: x kept, y and z flipped (z into the floor), in metres, its origin at
  // the synth world's point o on the floor, away from the person (whose pelvis is at x ~ 1.3 m).
  const Eigen::Matrix3d a = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Vector3d o(-1500, 2500, 0);
  cv::FileStorage calib(dir + "/calibration.yml", cv::FileStorage::WRITE);
  Json cameras = Json::array();
  for (int c = 0; c < static_cast<int>(truth.cameras().size()); ++c) {
    const Camera& cam = truth.cameras()[c];
    // X = o + 1000 A^T Xf, so Xc / 1000 = R A^T Xf + (R o + T) / 1000.
    const Eigen::Matrix3d r = cam.R * a.transpose();
    const Eigen::Vector3d t = (cam.R * o + cam.T) / 1000.0;
    cv::Mat k = (cv::Mat_<double>(3, 3) << cam.fc.x(), cam.alpha_c * cam.fc.x(), cam.cc.x(), 0,
                 cam.fc.y(), cam.cc.y(), 0, 0, 1);
    cv::Mat rm(3, 3, CV_64F), tm(3, 1, CV_64F), dist(1, 5, CV_64F);
    for (int i = 0; i < 3; ++i) {
      tm.at<double>(i) = t[i];
      for (int j = 0; j < 3; ++j) rm.at<double>(i, j) = r(i, j);
    }
    for (int i = 0; i < 5; ++i) dist.at<double>(i) = cam.kc[i];
    calib << cam.name << "{"
          << "camera_matrix" << k << "distortion_coefficients" << dist << "R" << rm << "T" << tm
          << "image_width" << cam.width << "image_height" << cam.height << "}";
    std::vector<cv::Mat> frames;
    for (int f = 0; f < kFrames; ++f) frames.push_back(truth.Image(f, c));
    WriteVideo(dir + "/" + cam.name + ".avi", frames);
    WriteVideo(dir + "/" + cam.name + "_empty.avi", std::vector<cv::Mat>(3, truth.Background(c)));
    cameras.push_back({{"name", cam.name},
                       {"video", cam.name + ".avi"},
                       {"background", cam.name + "_empty.avi"}});
  }
  calib.release();
  const Json spec = {{"name", "recording"},
                     {"calibration", {{"format", "opencv"}, {"file", "calibration.yml"}}},
                     {"world", {{"units", "m"}, {"up", "-z"}}},
                     {"cameras", cameras}};
  WriteFileAtomic(dir + "/import.json", spec.dump(2));
  const std::string log = dir + "/log.txt";
  ASSERT_EQ(testing::Shell(kMocap + " import " + dir + "/import.json --out " + dir + "/seq", log),
            0)
      << ReadFile(log);
  const SequenceReader imported(dir + "/seq");
  ASSERT_EQ(imported.header().frame_count, kFrames);
  EXPECT_FALSE(imported.has_ground_truth());

  // Without ground truth and without a start, `check` names what is missing.
  const int seed = run_seed ? std::atoi(run_seed) : 3;
  Json m = Manifest(dir + "/seq", dir + "/out_auto", seed);
  WriteFileAtomic(dir + "/no_start.json", m.dump(2));
  EXPECT_EQ(testing::Shell(kMocap + " check " + dir + "/no_start.json" + kPlugins, log), 1);
  EXPECT_NE(ReadFile(log).find("give a starting pose in /start/pose"), std::string::npos)
      << ReadFile(log);

  // Tracked from the truth (the synthesized sequence), and imported + automatic.
  WriteFileAtomic(dir + "/truth.json", Manifest(synth, dir + "/out_truth", seed).dump(2));
  ASSERT_EQ(testing::Shell(kMocap + " run " + dir + "/truth.json --threads 2" + kPlugins, log), 0)
      << ReadFile(log);
  m["start"] = {{"method", "auto"}};
  WriteFileAtomic(dir + "/auto.json", m.dump(2));
  ASSERT_EQ(testing::Shell(kMocap + " run " + dir + "/auto.json --threads 2" + kPlugins, log), 0)
      << ReadFile(log);
  const std::string auto_log = ReadFile(log);

  // The imported world against the synth world: X' = Q (X - o), from any camera (R' = R Q^T).
  const Eigen::Matrix3d q = imported.cameras()[0].R.transpose() * truth.cameras()[0].R;
  const Eigen::Vector3d origin =
      truth.cameras()[0].Center() - q.transpose() * imported.cameras()[0].Center();
  EXPECT_LT((origin - o).norm(), 1.0);
  const Json run = Json::parse(ReadFile(dir + "/out_auto/recording/run.json"));
  auto tracked = registry->CreateModel(
      "cone_body", ConfigNode(run["start"]["model_options"], "/model/options"), "/model/type");
  std::ifstream frames(dir + "/out_auto/recording/frames.jsonl");
  std::string line;
  std::getline(frames, line);  // provenance
  std::vector<double> errors;
  while (std::getline(frames, line)) {
    const Json r = Json::parse(line);
    ASSERT_FALSE(r.contains("error_mm"));
    State x(tracked->StateSize());
    for (int i = 0; i < x.size(); ++i) x[i] = r["pose"][i].get<double>();
    Endpoints e = tracked->ComputeEndpoints(x);
    for (int k = 0; k < kNumEndpoints; ++k) e.col(k) = q.transpose() * e.col(k) + origin;
    errors.push_back(AbsoluteError(e, truth.endpoints()[r["frame"].get<int>()]));
  }
  ASSERT_EQ(errors.size(), static_cast<size_t>(kFrames));
  const double auto_error = Summarize(errors).mean;
  const double truth_error =
      Json::parse(ReadFile(dir + "/out_truth/recording/run.json"))["error_mm"]["mean"]
          .get<double>();
  std::cout << "tracked from the truth: " << truth_error
            << " mm; imported and initialised automatically: " << auto_error << " mm\n";
  EXPECT_LE(auto_error, 1.10 * truth_error) << auto_log;
}

}  // namespace
}  // namespace mocap
