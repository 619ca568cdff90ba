#include "mocap/bvh.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "test_data.h"

namespace mocap {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Writes `text` to a fresh file in the temp folder and removes it again.
class TempFile {
 public:
  TempFile(const std::string& name, const std::string& text) {
    const char* tmp = std::getenv("TMPDIR");
    path_ = std::string(tmp ? tmp : "/tmp") + "/mocap_bvh_test_" + std::to_string(getpid()) + "_" +
            name;
    std::ofstream(path_) << text;
  }
  ~TempFile() { std::remove(path_.c_str()); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

using testing::SharedFile;

// The numbers of motion line `frame` (0-based), read without the parser under test.
std::vector<double> MotionLine(const std::string& path, int frame) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line) && line.rfind("Frame Time", 0) != 0) {
  }
  for (int i = 0; i <= frame; ++i) std::getline(in, line);
  std::istringstream words(line);
  std::vector<double> v;
  double x;
  while (words >> x) v.push_back(x);
  return v;
}

// The convention worked out by hand: file (x, y, z) -> world (-x, z, y), see bvh.h.
Eigen::Vector3d FileToWorld(const Eigen::Vector3d& p, double unit) {
  return unit * Eigen::Vector3d(-p.x(), p.z(), p.y());
}

Eigen::Matrix3d Rot(int axis, double degrees) {
  return Eigen::AngleAxisd(degrees * kDeg, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
}

const char kTiny[] =
    "HIERARCHY\n"                                                                 // 1
    "ROOT Root\n"                                                                 // 2
    "{\n"                                                                         // 3
    "  OFFSET 0 0 0\n"                                                            // 4
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"  // 5
    "  JOINT Arm\n"                                                               // 6
    "  {\n"                                                                       // 7
    "    OFFSET 1 0 0\n"                                                          // 8
    "    CHANNELS 3 Zrotation Xrotation Yrotation\n"                              // 9
    "    End Site\n"                                                              // 10
    "    {\n"                                                                     // 11
    "      OFFSET 0 2 0\n"                                                        // 12
    "    }\n"                                                                     // 13
    "  }\n"                                                                       // 14
    "}\n"                                                                         // 15
    "MOTION\n"                                                                    // 16
    "Frames: 2\n"                                                                 // 17
    "Frame Time: 0.5\n"                                                           // 18
    "1 2 3 0 0 0 0 0 0\n"                                                         // 19
    "1 2 3 90 90 0 0 90 0\n";                                                     // 20

TEST(Bvh, TinyClipParsesAndTransformsAsComputedByHand) {
  TempFile file("tiny.bvh", kTiny);
  const BvhClip clip = ReadBvh(file.path());
  ASSERT_EQ(clip.joints.size(), 3u);
  EXPECT_EQ(clip.joints[0].name, "Root");
  EXPECT_EQ(clip.joints[1].parent, 0);
  EXPECT_EQ(clip.joints[2].name, "Arm_End");
  EXPECT_EQ(clip.joints[2].parent, 1);
  EXPECT_TRUE(clip.joints[2].channels.empty());
  EXPECT_EQ(clip.joints[1].channel_offset, 6);
  EXPECT_EQ(clip.channel_count, 9);
  ASSERT_EQ(clip.frames.size(), 2u);
  EXPECT_DOUBLE_EQ(clip.fps(), 2.0);
  EXPECT_EQ(clip.JointIndex("Arm"), 1);
  EXPECT_EQ(clip.JointIndex("Leg"), -1);

  const BvhFrameConvention convention(10.0);  // cm
  EXPECT_DOUBLE_EQ(convention.axes.determinant(), 1.0);
  // Frame 0, rest pose: file Root (1,2,3), Arm (2,2,3), Arm_End (2,4,3).
  auto g = BvhGlobalTransforms(clip, 0, convention);
  EXPECT_TRUE(g[0].translation().isApprox(Eigen::Vector3d(-10, 30, 20)));
  EXPECT_TRUE(g[1].translation().isApprox(Eigen::Vector3d(-20, 30, 20)));
  EXPECT_TRUE(g[2].translation().isApprox(Eigen::Vector3d(-20, 30, 40)));
  EXPECT_TRUE(g[1].linear().isIdentity(1e-12));
  // Frame 1: root Rz(90) Rx(90) (file order); (1,0,0) -> Rx: (1,0,0) -> Rz: (0,1,0), so Arm is
  // at (1,3,3). Arm_End: (0,2,0) -> Arm's Rx(90): (0,0,2) -> root Rx: (0,-2,0) -> Rz: (2,0,0),
  // so (3,3,3). The other order (Rx Rz) would put Arm at (1,2,4).
  g = BvhGlobalTransforms(clip, 1, convention);
  EXPECT_TRUE(g[0].translation().isApprox(Eigen::Vector3d(-10, 30, 20)));
  EXPECT_TRUE(g[1].translation().isApprox(FileToWorld({1, 3, 3}, 10)));
  EXPECT_TRUE(g[2].translation().isApprox(FileToWorld({3, 3, 3}, 10)));
  const Eigen::Matrix3d a = convention.axes;
  EXPECT_TRUE(g[1].linear().isApprox(a * Rot(2, 90) * Rot(0, 90) * Rot(0, 90) * a.transpose()));
  // Half-way: rotations slerp, so the arm keeps its length (a linear blend would shorten it).
  g = BvhGlobalTransforms(clip, 0.5, convention);
  EXPECT_NEAR((g[1].translation() - g[0].translation()).norm(), 10.0, 1e-9);
  EXPECT_NEAR((g[2].translation() - g[1].translation()).norm(), 20.0, 1e-9);
  const Eigen::Quaterniond half =
      Eigen::Quaterniond::Identity().slerp(0.5, Eigen::Quaterniond(Rot(2, 90) * Rot(0, 90)));
  EXPECT_TRUE(g[0].linear().isApprox(a * half.toRotationMatrix() * a.transpose()));
  EXPECT_THROW(BvhGlobalTransforms(clip, 1.5, convention), std::out_of_range);
  EXPECT_THROW(BvhGlobalTransforms(clip, -0.1, convention), std::out_of_range);
  BvhFrameConvention mirrored(10.0);
  mirrored.axes(0, 0) = 1;  // det -1 would swap left and right
  EXPECT_THROW(BvhGlobalTransforms(clip, 0, mirrored), std::invalid_argument);
}

// The message of ReadBvh's exception for `text`, "" when it parses.
std::string ParseError(const std::string& name, const std::string& text) {
  TempFile file(name, text);
  try {
    ReadBvh(file.path());
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    const size_t cut = what.find(name);
    return cut == std::string::npos ? what : what.substr(cut);
  }
  return "";
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  text.replace(text.find(from), from.size(), to);
  return text;
}

TEST(Bvh, MalformedFilesNameFileAndLine) {
  const std::string tiny = kTiny;
  EXPECT_EQ(ParseError("a.bvh", Replace(tiny, "OFFSET 1 0 0", "OFFST 1 0 0")).rfind("a.bvh:8: ", 0),
            0u)
      << ParseError("a.bvh", Replace(tiny, "OFFSET 1 0 0", "OFFST 1 0 0"));
  const std::string bad_number = ParseError("b.bvh", Replace(tiny, "OFFSET 1 0 0", "OFFSET 1 x 0"));
  EXPECT_EQ(bad_number.rfind("b.bvh:8: expected a number", 0), 0u) << bad_number;
  const std::string channel = ParseError("c.bvh", Replace(tiny, "CHANNELS 3 Z", "CHANNELS 3 W"));
  EXPECT_EQ(channel.rfind("c.bvh:9: unknown channel", 0), 0u) << channel;
  const std::string short_frame = ParseError("d.bvh", Replace(tiny, "1 2 3 90 90 0 0 90 0", "1 2"));
  EXPECT_EQ(short_frame.rfind("d.bvh:20: expected 9 values", 0), 0u) << short_frame;
  const std::string missing = ParseError("e.bvh", Replace(tiny, "Frames: 2", "Frames: 3"));
  EXPECT_EQ(missing.rfind("e.bvh:20: file ends after 2 of 3 frames", 0), 0u) << missing;
  const std::string unclosed = ParseError("f.bvh", tiny.substr(0, tiny.find("  }\n}")));
  EXPECT_NE(unclosed.find("f.bvh:"), std::string::npos) << unclosed;
  EXPECT_NE(ParseError("g.bvh", Replace(tiny, "HIERARCHY", "HIERARCHIE")).find("g.bvh:1: "),
            std::string::npos);
  EXPECT_THROW(ReadBvh("/nonexistent/clip.bvh"), std::runtime_error);
}

TEST(Bvh, ResamplingTo60HzHitsEverySecondFrame) {
  // CMU prints 120 Hz as ".0083333": the reader snaps it to exactly 120 Hz.
  std::string text = std::string(kTiny);
  text = text.substr(0, text.find("MOTION")) + "MOTION\nFrames: 9\nFrame Time: .0083333\n";
  for (int f = 0; f < 9; ++f) {
    text += std::to_string(f) + " 2 3 " + std::to_string(10 * f) + " " + std::to_string(-7 * f) +
            " 1 " + std::to_string(3 * f) + " 5 " + std::to_string(f * f) + "\n";
  }
  TempFile file("resample.bvh", text);
  const BvhClip clip = ReadBvh(file.path());
  EXPECT_EQ(clip.fps(), 120.0);
  const std::vector<double> frames = ResampleFrames(clip, 1, 4, 60);
  ASSERT_EQ(frames, (std::vector<double>{1, 3, 5, 7}));
  const BvhFrameConvention convention(kCmuUnitMm);
  for (size_t k = 0; k < frames.size(); ++k) {
    const auto resampled = BvhGlobalTransforms(clip, frames[k], convention);
    const auto exact = BvhGlobalTransforms(clip, static_cast<int>(1 + 2 * k), convention);
    for (size_t j = 0; j < exact.size(); ++j) EXPECT_EQ(resampled[j].matrix(), exact[j].matrix());
  }
  EXPECT_THROW(ResampleFrames(clip, 1, 5, 60), std::out_of_range);  // would need frame 9
  const std::vector<double> up = ResampleFrames(clip, 0, 3, 240);
  EXPECT_EQ(up, (std::vector<double>{0, 0.5, 1}));
}

class CmuWalk : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = SharedFile("cmu-walk/12_03_walk.bvh");
    if (path_.empty()) {
      GTEST_SKIP() << "../shared/data/cmu-walk/12_03_walk.bvh not found (set MOCAP_SHARED_DATA)";
    }
    clip_ = ReadBvh(path_);
  }
  std::string path_;
  BvhClip clip_;
  const BvhFrameConvention convention_{kCmuUnitMm};
};

TEST_F(CmuWalk, JointPositionsAtKnownFrames) {
  EXPECT_EQ(clip_.joints.size(), 38u);  // 31 joints and 7 end sites
  EXPECT_EQ(clip_.frames.size(), 566u);
  EXPECT_EQ(clip_.channel_count, 96);
  EXPECT_EQ(clip_.fps(), 120.0);
  const int hips = clip_.JointIndex("Hips");
  const int up_leg = clip_.JointIndex("LeftUpLeg");
  ASSERT_EQ(hips, 0);
  ASSERT_GE(up_leg, 0);
  ASSERT_EQ(clip_.joints[up_leg].parent, clip_.JointIndex("LHipJoint"));
  ASSERT_EQ(clip_.joints[clip_.JointIndex("LHipJoint")].parent, hips);
  for (int frame : {0, 1, 300}) {
    const std::vector<double> v = MotionLine(path_, frame);
    ASSERT_EQ(v.size(), 96u);
    const auto g = BvhGlobalTransforms(clip_, frame, convention_);
    const Eigen::Vector3d root(v[0], v[1], v[2]);
    EXPECT_TRUE(g[hips].translation().isApprox(FileToWorld(root, kCmuUnitMm), 1e-12));
    // Root and LHipJoint channels are "Zrotation Yrotation Xrotation": R = Rz Ry Rx.
    const Eigen::Matrix3d r_root = Rot(2, v[3]) * Rot(1, v[4]) * Rot(0, v[5]);
    const Eigen::Matrix3d r_hip_joint = Rot(2, v[6]) * Rot(1, v[7]) * Rot(0, v[8]);
    const Eigen::Vector3d offset(2.10660, -1.59283, 1.11709);  // LeftUpLeg's OFFSET
    const Eigen::Vector3d file = root + r_root * (r_hip_joint * offset);
    EXPECT_LT((g[up_leg].translation() - FileToWorld(file, kCmuUnitMm)).norm(), 1e-9)
        << "frame " << frame;
  }
}

TEST_F(CmuWalk, UprightWalkingForwardWithTheLeftOnTheLeft) {
  const EndpointJointMap map = DefaultEndpointMap(clip_);
  EXPECT_EQ(map.at("upperLLegProximal"), "LeftUpLeg");
  EXPECT_EQ(map.at("headDistal"), "Head_End");
  const int last = static_cast<int>(clip_.frames.size()) - 1;
  // Frame 0 is the conversion's reference pose; the walk is frames 1..565.
  const Endpoints start = BvhEndpoints(clip_, 1, convention_, map);
  const Endpoints end = BvhEndpoints(clip_, last, convention_, map);
  const Eigen::Vector3d travel = end.col(kTorsoDistal) - start.col(kTorsoDistal);
  // Measured: (-216, 3887, -30) mm, i.e. 3.9 m along world +y.
  EXPECT_GT(travel.y(), 3000);
  EXPECT_LT(std::abs(travel.x()), 0.1 * travel.y());
  EXPECT_LT(std::abs(travel.z()), 100);
  const Eigen::Vector3d forward = Eigen::Vector3d(travel.x(), travel.y(), 0).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ());  // +x for +y
  double min_head = 1e9, min_head_over_hips = 1e9, min_facing = 1e9;
  for (int f = 1; f <= last; f += 4) {
    const Endpoints e = BvhEndpoints(clip_, f, convention_, map);
    const Eigen::Vector3d pelvis = e.col(kTorsoDistal);
    const double hips_z = 0.5 * (e(2, kLeftUpperLegProximal) + e(2, kRightUpperLegProximal));
    min_head = std::min(min_head, e(2, kHeadDistal));
    min_head_over_hips = std::min(min_head_over_hips, e(2, kHeadDistal) - hips_z);
    // Left joints on the subject's left when facing the direction of travel.
    EXPECT_LT((e.col(kLeftUpperLegProximal) - pelvis).dot(right), -50) << "frame " << f;
    EXPECT_GT((e.col(kRightUpperLegProximal) - pelvis).dot(right), 50) << "frame " << f;
    EXPECT_LT((e.col(kLeftUpperArmProximal) - e.col(kRightUpperArmProximal)).dot(right), -200)
        << "frame " << f;
    // And the body faces its direction of travel: up x (left-to-right hip line).
    const Eigen::Vector3d hip_line = e.col(kRightUpperLegProximal) - e.col(kLeftUpperLegProximal);
    const Eigen::Vector3d facing = Eigen::Vector3d::UnitZ().cross(hip_line).normalized();
    min_facing = std::min(min_facing, facing.dot(forward));
    // Head lengths (the Head_End choice of DefaultEndpointMap): Neck -> Head_End 307-309 mm,
    // Neck -> Head 207 mm.
    const auto g = BvhGlobalTransforms(clip_, f, convention_);
    const Eigen::Vector3d neck = g[clip_.JointIndex("Neck")].translation();
    EXPECT_NEAR((g[clip_.JointIndex("Head_End")].translation() - neck).norm(), 308, 5);
    EXPECT_NEAR((g[clip_.JointIndex("Head")].translation() - neck).norm(), 207, 5);
  }
  // Measured: the top of the head stays above 1410 mm, 570 mm above the hip joints.
  EXPECT_GT(min_head, 1350);
  EXPECT_GT(min_head_over_hips, 500);
  EXPECT_GT(min_facing, 0.8);
  // At rest (frame 0) the toes point forward (world +y) and the left hip is at -x.
  const auto rest = BvhGlobalTransforms(clip_, 0, convention_);
  const Eigen::Vector3d toe = rest[clip_.JointIndex("LeftToeBase")].translation() -
                              rest[clip_.JointIndex("LeftFoot")].translation();
  EXPECT_GT(toe.y(), 0.9 * toe.norm());
  EXPECT_LT(rest[clip_.JointIndex("LeftUpLeg")].translation().x(), rest[0].translation().x());
}

TEST(Bvh, BoxingToesEndpointsAndSegmentLengths) {
  const std::string path = "/usr/share/assimp/models/BVH/Boxing_Toes.bvh";
  if (!std::ifstream(path).good()) {
    GTEST_SKIP() << path << " not found (Debian package assimp-testmodels)";
  }
  const BvhClip clip = ReadBvh(path);
  EXPECT_EQ(clip.frames.size(), 3069u);  // the file has one more frame line than it declares
  EXPECT_EQ(clip.fps(), 100.0);
  EXPECT_EQ(clip.joints.size(), 26u);  // 21 joints and 5 end sites
  const EndpointJointMap map = DefaultEndpointMap(clip);
  EXPECT_EQ(map.size(), static_cast<size_t>(kNumEndpoints));
  EXPECT_EQ(map.at("upperLLegProximal"), "LeftHip");
  EXPECT_EQ(map.at("lowerRArmDistal"), "RightWrist");
  const BvhFrameConvention convention(10.0);  // centimetres
  for (int frame : {0, 1500, 3068}) {
    const Endpoints e = BvhEndpoints(clip, frame, convention, map);
    ASSERT_TRUE(e.allFinite());
    auto length = [&](int a, int b) { return (e.col(a) - e.col(b)).norm(); };
    // Offsets: torso 8.3 + 22.4 + 22.4 cm, head 28, arms 25.6 / 23.5, legs 42.2 / 43.4.
    // The spine and neck bend, so their chords are at most the offsets' sums.
    EXPECT_GT(length(kTorsoProximal, kTorsoDistal), 480);
    EXPECT_LT(length(kTorsoProximal, kTorsoDistal), 532);
    EXPECT_GT(length(kHeadDistal, kHeadProximal), 200);  // 238 mm at frame 1500: chin tucked
    EXPECT_LT(length(kHeadDistal, kHeadProximal), 281);
    EXPECT_NEAR(length(kLeftUpperArmDistal, kLeftUpperArmProximal), 256, 1);
    EXPECT_NEAR(length(kRightLowerArmDistal, kRightLowerArmProximal), 235, 1);
    EXPECT_NEAR(length(kLeftUpperLegDistal, kLeftUpperLegProximal), 422, 1);
    EXPECT_NEAR(length(kRightLowerLegDistal, kRightLowerLegProximal), 434, 1);
    EXPECT_NEAR(length(kLeftUpperLegProximal, kRightUpperLegProximal), 240, 1);
    // The pelvis is the middle of the hip line.
    EXPECT_LT(
        (e.col(kTorsoDistal) - 0.5 * (e.col(kLeftUpperLegProximal) + e.col(kRightUpperLegProximal)))
            .norm(),
        1e-9);
    EXPECT_GT(e(2, kHeadDistal), 1500);  // standing
    EXPECT_EQ(e.col(kLeftUpperArmDistal), e.col(kLeftLowerArmProximal));
    EXPECT_EQ(e.col(kRightUpperLegDistal), e.col(kRightLowerLegProximal));
  }
}

TEST(Bvh, EndpointMapErrors) {
  TempFile file("map.bvh", kTiny);
  const BvhClip clip = ReadBvh(file.path());
  EXPECT_THROW(DefaultEndpointMap(clip), std::runtime_error);
  EndpointJointMap map = {{"torsoDistal", "Root"}, {"headDistal", "Arm_End"}};
  const Endpoints e = BvhEndpoints(clip, 0, BvhFrameConvention(), map);
  EXPECT_TRUE(e.col(kTorsoDistal).isApprox(Eigen::Vector3d(-1, 3, 2)));
  EXPECT_TRUE(e.col(kHeadDistal).allFinite());
  EXPECT_FALSE(e.col(kHeadProximal).allFinite());  // not mapped: NaN
  // "A+B" is the mean of the two joints.
  const Endpoints mean =
      BvhEndpoints(clip, 0, BvhFrameConvention(), {{"torsoDistal", "Root+Arm_End"}});
  EXPECT_TRUE(
      mean.col(kTorsoDistal).isApprox(0.5 * (e.col(kTorsoDistal) + e.col(kHeadDistal)), 1e-12));
  EXPECT_THROW(BvhEndpoints(clip, 0, BvhFrameConvention(), {{"torsoDistal", "Root+"}}),
               std::runtime_error);
  EXPECT_THROW(BvhEndpoints(clip, 0, BvhFrameConvention(), {{"torsoDistal", "Root+Nope"}}),
               std::runtime_error);
  map["headProximal"] = "Neck";
  try {
    BvhEndpoints(clip, 0, BvhFrameConvention(), map);
    ADD_FAILURE() << "expected an error";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("'Neck'"), std::string::npos) << error.what();
  }
  EXPECT_THROW(BvhEndpoints(clip, 0, BvhFrameConvention(), {{"pelvis", "Root"}}),
               std::runtime_error);
}

}  // namespace
}  // namespace mocap
