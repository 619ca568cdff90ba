// Motion export: BVH read back by the project's own reader, CSV, TRC and C3D parsed back.
#include "mocap/motion_export.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>

#include "mocap/skeleton.h"

namespace mocap {
namespace {

// A skeleton with dimensions unlike the defaults, and a few states across its limits.
Motion TestMotion(bool ankles, int frames, std::uint32_t seed, bool chest = false) {
  BodyDimensions d;
  d.chest = chest;
  d.torso_length = 555;
  d.upper_arm_length = 301;
  d.lower_leg_length = 447;
  d.hip_half_width = 88;
  d.ankles = ankles;
  Motion m;
  auto model = std::make_shared<KinematicSkeleton>(d);
  m.model = model;
  m.fps = 60;
  std::mt19937 rng(seed);
  for (int k = 0; k < frames; ++k) {
    State x(model->StateSize());
    for (int i = 0; i < x.size(); ++i) {
      const double lo = std::max(model->lower_limits()[i], -3000.0);
      const double hi = std::min(model->upper_limits()[i], 3000.0);
      x[i] = std::uniform_real_distribution<double>(lo, hi)(rng);
    }
    m.states.push_back(x);
    m.frames.push_back(7 + k);
  }
  // Gimbal lock of a ZXY block: the upper arm's b at +-90 degrees.
  State lock = model->DefaultPose();
  lock[model->links()[kLeftUpperArm].dof_offset + 1] = M_PI / 2;
  lock[model->links()[kLeftUpperArm].dof_offset] = 0.7;
  lock[model->links()[kLeftUpperArm].dof_offset + 2] = -0.4;
  lock[model->links()[kRightUpperArm].dof_offset + 1] = -M_PI / 2;
  m.states.push_back(lock);
  m.frames.push_back(m.frames.back() + 1);
  return m;
}

std::vector<std::vector<std::string>> Rows(const std::string& text, char sep) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream l(line);
    while (std::getline(l, cell, sep)) cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

// 0: 10 links; 1: with ankles; 2: with ankles and the chest (a link whose parent comes before
// it but whose children, the head and arms, come before it too).
class BvhExport : public ::testing::TestWithParam<int> {};

TEST_P(BvhExport, ReadBackReproducesEveryJointAndEndpointUnderOneMillimetre) {
  const Motion m = TestMotion(GetParam() >= 1, 20, 5, GetParam() == 2);
  const BvhClip clip = ParseBvhText(BvhText(m), "export.bvh");
  ASSERT_EQ(clip.frames.size(), m.states.size());
  EXPECT_DOUBLE_EQ(clip.fps(), 60.0);
  const auto& links = m.model->links();
  // One joint per link, with its name, plus the End Sites.
  for (const auto& l : links) ASSERT_GE(clip.JointIndex(l.name), 0) << l.name;
  const EndpointJointMap map = BvhTextEndpointMap(*m.model);
  EXPECT_EQ(map.size(), static_cast<size_t>(kNumEndpoints));
  const BvhFrameConvention convention;  // the reader's default: y up, mm
  double worst = 0;
  for (size_t k = 0; k < m.states.size(); ++k) {
    const auto bvh = BvhGlobalTransforms(clip, static_cast<double>(k), convention);
    const auto fk = m.model->ForwardKinematics(m.states[k]);
    for (size_t i = 0; i < links.size(); ++i) {
      const auto& g = bvh[clip.JointIndex(links[i].name)];
      const double d = (g.translation() - fk[i].translation()).norm();
      worst = std::max(worst, d);
      EXPECT_LT(d, 1.0) << "frame " << k << " " << links[i].name;
      // The frames agree too, not just the origins.
      EXPECT_TRUE(g.linear().isApprox(fk[i].linear(), 1e-6)) << "frame " << k << " " << i;
    }
    const Endpoints read = BvhEndpoints(clip, static_cast<double>(k), convention, map);
    const Endpoints model = m.model->ComputeEndpoints(m.states[k]);
    for (int e = 0; e < kNumEndpoints; ++e) {
      const double d = (read.col(e) - model.col(e)).norm();
      worst = std::max(worst, d);
      EXPECT_LT(d, 1.0) << "frame " << k << " " << EndpointName(e);
    }
  }
  EXPECT_LT(worst, 1e-3);  // printed with 6 decimals: far below the millimetre
}

INSTANTIATE_TEST_SUITE_P(Models, BvhExport, ::testing::Values(0, 1, 2));

TEST(BvhExport, OffsetsAreTheBodysDimensionsAtTheRestPose) {
  const Motion m = TestMotion(false, 1, 1);
  const BvhClip clip = ParseBvhText(BvhText(m), "export.bvh");
  // File axes: y up, the subject's left at +x (bvh.h).
  EXPECT_EQ(clip.joints[0].channels.size(), 6u);
  EXPECT_EQ(clip.joints[0].channels[0], "Xposition");
  const auto& head = clip.joints[clip.JointIndex("head")];
  EXPECT_NEAR(head.offset.y(), 555, 1e-6);
  const auto& elbow = clip.joints[clip.JointIndex("left_lower_arm")];
  EXPECT_NEAR(elbow.offset.y(), -301, 1e-6);
  EXPECT_EQ(elbow.channels, (std::vector<std::string>{"Zrotation", "Xrotation", "Yrotation"}));
  const auto& hip = clip.joints[clip.JointIndex("left_upper_leg")];
  EXPECT_NEAR(hip.offset.x(), 88, 1e-6);
  EXPECT_GE(clip.JointIndex("left_lower_leg_End"), 0);
  EXPECT_NEAR(clip.joints[clip.JointIndex("left_lower_leg_End")].offset.y(), -447, 1e-6);
}

TEST(VirtualJoints, AreTheMetricsJoints) {
  // For the skeleton the paired endpoints coincide, so each joint's error against a truth at the
  // origin is the distance of the joint's position from it.
  const Motion m = TestMotion(false, 3, 2);
  const Endpoints origin = Endpoints::Zero();
  for (const State& x : m.states) {
    const Endpoints e = m.model->ComputeEndpoints(x);
    const auto joints = VirtualJoints(e);
    const auto errors = JointErrors(e, origin);
    for (int j = 0; j < kNumJoints; ++j) EXPECT_NEAR(joints[j].norm(), errors[j], 1e-9) << j;
  }
}

TEST(JointsCsv, ParsesBackToTheJointsAndEndpoints) {
  const Motion m = TestMotion(false, 4, 3);
  const auto rows = Rows(JointsCsvText(m), ',');
  ASSERT_EQ(rows.size(), m.states.size() + 1);
  const auto& header = rows[0];
  ASSERT_EQ(header.size(), 2u + 3 * (kNumJoints + kNumEndpoints));
  EXPECT_EQ(header[0], "frame");
  EXPECT_EQ(header[1], "time_s");
  EXPECT_EQ(header[2], "thorax_x_mm");
  EXPECT_EQ(header[2 + 3 * 14 + 2], "head_z_mm");
  EXPECT_EQ(header[2 + 3 * kNumJoints], std::string(EndpointName(0)) + "_x_mm");
  EXPECT_EQ(header.back(), std::string(EndpointName(kNumEndpoints - 1)) + "_z_mm");
  for (size_t k = 0; k < m.states.size(); ++k) {
    const auto& row = rows[k + 1];
    ASSERT_EQ(row.size(), header.size());
    EXPECT_EQ(std::stoi(row[0]), m.frames[k]);
    EXPECT_NEAR(std::stod(row[1]), (m.frames[k] - m.frames[0]) / 60.0, 5e-7);
    const Endpoints e = m.model->ComputeEndpoints(m.states[k]);
    const auto joints = VirtualJoints(e);
    for (int j = 0; j < kNumJoints; ++j) {
      for (int a = 0; a < 3; ++a) EXPECT_NEAR(std::stod(row[2 + 3 * j + a]), joints[j][a], 5e-4);
    }
    for (int i = 0; i < kNumEndpoints; ++i) {
      for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(std::stod(row[2 + 3 * (kNumJoints + i) + a]), e(a, i), 5e-4);
      }
    }
  }
}

TEST(Trc, ParsesBackWithHeaderMarkersAndValues) {
  const Motion m = TestMotion(false, 5, 4);
  const auto rows = Rows(TrcText(m, "walk.trc"), '\t');
  ASSERT_GE(rows.size(), 6u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"PathFileType", "4", "(X/Y/Z)", "walk.trc"}));
  EXPECT_EQ(rows[1],
            (std::vector<std::string>{"DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units",
                                      "OrigDataRate", "OrigDataStartFrame", "OrigNumFrames"}));
  ASSERT_EQ(rows[2].size(), 8u);
  EXPECT_DOUBLE_EQ(std::stod(rows[2][0]), 60.0);
  EXPECT_EQ(std::stoi(rows[2][2]), static_cast<int>(m.states.size()));
  EXPECT_EQ(std::stoi(rows[2][3]), kNumJoints);
  EXPECT_EQ(rows[2][4], "mm");
  // Marker names at columns 2, 5, 8, ...; coordinate labels X1 Y1 Z1 ... below them.
  for (int j = 0; j < kNumJoints; ++j) {
    ASSERT_GT(rows[3].size(), static_cast<size_t>(2 + 3 * j));
    EXPECT_EQ(rows[3][2 + 3 * j], JointName(j));
    EXPECT_EQ(rows[4][2 + 3 * j], "X" + std::to_string(j + 1));
    EXPECT_EQ(rows[4][4 + 3 * j], "Z" + std::to_string(j + 1));
  }
  EXPECT_EQ(rows[3][0], "Frame#");
  EXPECT_EQ(rows[3][1], "Time");
  EXPECT_TRUE(rows[5].empty());
  ASSERT_EQ(rows.size(), 6 + m.states.size());
  for (size_t k = 0; k < m.states.size(); ++k) {
    const auto& row = rows[6 + k];
    ASSERT_EQ(row.size(), 2u + 3 * kNumJoints);
    EXPECT_EQ(std::stoi(row[0]), static_cast<int>(k) + 1);
    const auto joints = VirtualJoints(m.model->ComputeEndpoints(m.states[k]));
    for (int j = 0; j < kNumJoints; ++j) {
      // OpenSim's y-up axes: (X, Y, Z) = world (y, z, x).
      EXPECT_NEAR(std::stod(row[2 + 3 * j]), joints[j].y(), 5e-4);
      EXPECT_NEAR(std::stod(row[3 + 3 * j]), joints[j].z(), 5e-4);
      EXPECT_NEAR(std::stod(row[4 + 3 * j]), joints[j].x(), 5e-4);
    }
  }
}

TEST(C3dExport, ReadsBackAsTheJointsAtTheRateAndFirstFrame) {
  const Motion m = TestMotion(true, 6, 9);
  const std::string path = ::testing::TempDir() + "/mocap_motion_export_test.c3d";
  WriteC3d(path, MotionC3d(m), C3dWriteOptions{});
  const C3dData d = ReadC3d(path);
  std::remove(path.c_str());
  ASSERT_EQ(d.PointCount(), kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) EXPECT_EQ(d.labels[j], JointName(j));
  EXPECT_DOUBLE_EQ(d.rate_hz, 60.0);
  EXPECT_EQ(d.first_frame, m.frames.front() + 1);
  ASSERT_EQ(d.frames.size(), m.states.size());
  double worst = 0;
  for (size_t k = 0; k < m.states.size(); ++k) {
    const auto joints = VirtualJoints(m.model->ComputeEndpoints(m.states[k]));
    for (int j = 0; j < kNumJoints; ++j) {
      worst = std::max(worst, (d.frames[k].col(j) - joints[j]).norm());
    }
  }
  EXPECT_LT(worst, 1e-3);  // float32 of positions within a few metres: world mm, z up as ours
}

TEST(MotionExport, RefusesStatesOfTheWrongSize) {
  Motion m = TestMotion(false, 2, 6);
  m.states[1] = State::Zero(3);
  try {
    BvhText(m);
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("frame 8"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mocap
