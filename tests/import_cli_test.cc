// `mocap import` as a user runs it: a synthetic sequence's images and HumanEva .cal files imported
// back, the summary printed, and bad input refused with the named error and a non-zero exit.
#include <gtest/gtest.h>

#include <filesystem>

#include "mocap/config.h"
#include "mocap/io.h"
#include "mocap/sequence.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";

TEST(ImportCli, ImportsASynthesizedRecordingBack) {
  const std::string dir = testing::FreshDir("import_cli");
  const std::string log = dir + "/log.txt";
  ASSERT_EQ(
      testing::Shell(kMocap + " synth --out " + dir +
                         "/syn --frames 5 --cameras 2 --threads 2 --plugin-dir " + MOCAP_PLUGIN_DIR,
                     log),
      0)
      << ReadFile(log);
  Json spec = {
      {"fps", 60},
      {"calibration",
       {{"format", "humaneva"},
        {"files", {{"C1", "syn/calibration/C1.cal"}, {"C2", "syn/calibration/C2.cal"}}}}},
      {"cameras",
       {{{"name", "C1"}, {"images", "syn/images/C1"}, {"background", "syn/background/C1.png"}},
        {{"name", "C2"}, {"images", "syn/images/C2"}, {"background", "syn/background/C2.png"}}}}};
  WriteFileAtomic(dir + "/spec.json", spec.dump());
  ASSERT_EQ(
      testing::Shell(kMocap + " import " + dir + "/spec.json --out " + dir + "/seq --step 2", log),
      0)
      << ReadFile(log);
  const std::string out = ReadFile(log);
  EXPECT_NE(out.find("imported 3 frames of 2 cameras"), std::string::npos) << out;
  EXPECT_NE(out.find(dir + "/seq/check/C2.png"), std::string::npos) << out;

  const SequenceReader original(dir + "/syn"), imported(dir + "/seq");
  EXPECT_EQ(imported.header().frame_count, 3);
  EXPECT_DOUBLE_EQ(imported.header().fps, 30.0);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(imported.cameras()[c].R, original.cameras()[c].R);  // mm, z up: unchanged
    EXPECT_EQ(imported.cameras()[c].T, original.cameras()[c].T);
    cv::Mat diff;
    cv::absdiff(imported.Image(2, c), original.Image(4, c), diff);
    EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
  }
  EXPECT_FALSE(imported.has_ground_truth());

  // Bad input: the JSON path of an unknown up axis, a non-zero exit, nothing written.
  spec["world"] = {{"up", "north"}};
  WriteFileAtomic(dir + "/bad.json", spec.dump());
  EXPECT_EQ(testing::Shell(kMocap + " import " + dir + "/bad.json --out " + dir + "/bad", log), 1);
  EXPECT_NE(ReadFile(log).find("bad.json: /world/up: must be one of"), std::string::npos)
      << ReadFile(log);
  EXPECT_FALSE(fs::exists(dir + "/bad"));
  EXPECT_EQ(
      testing::Shell(kMocap + " import " + dir + "/spec.json --out " + dir + "/bad --step 0", log),
      2);
}

}  // namespace
}  // namespace mocap
