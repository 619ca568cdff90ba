#include "mocap/ik.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>

#include "mocap/bvh.h"
#include "test_data.h"

namespace mocap {
namespace {

// A random pose well inside the limits, with elbows and knees bent enough that the upper limbs'
// twist is observable (a straight limb leaves it free, and no fit could recover it).
State RandomPose(const BodyModel& model, std::mt19937* rng) {
  State x = State::Zero(model.StateSize());
  for (int i = 0; i < x.size(); ++i) {
    double lo = model.lower_limits()[i], hi = model.upper_limits()[i];
    if (model.dof_kinds()[i] == DofKind::kTranslation) {
      lo = -1000, hi = 1000;
    } else {
      lo = std::max(lo, -1.2), hi = std::min(hi, 1.2);
      const double margin = 0.1 * (hi - lo);
      lo += margin, hi -= margin;
    }
    if (model.dof_kinds()[i] == DofKind::kHinge) lo = std::max(lo, 0.4);
    x[i] = std::uniform_real_distribution<double>(lo, hi)(*rng);
  }
  x[2] += 1000;  // standing height
  return x;
}

double Rms(const Endpoints& a, const Endpoints& b) {
  return std::sqrt((a - b).colwise().squaredNorm().mean());
}

TEST(Ik, FitStateRecoversARandomPoseFromAPerturbedStart) {
  std::mt19937 rng(7);
  for (bool ankles : {false, true}) {
    BodyDimensions d;
    d.ankles = ankles;
    KinematicSkeleton model(d);
    for (int trial = 0; trial < 5; ++trial) {
      const State truth = RandomPose(model, &rng);
      const Endpoints target = model.ComputeEndpoints(truth);
      State start = truth;
      std::normal_distribution<double> angle(0, 0.15), shift(0, 50);
      for (int i = 0; i < start.size(); ++i) {
        start[i] += model.dof_kinds()[i] == DofKind::kTranslation ? shift(rng) : angle(rng);
      }
      model.ReflectIntoLimits(&start);
      ASSERT_GT(Rms(model.ComputeEndpoints(start), target), 20);
      const IkResult r = FitState(model, target, start);
      EXPECT_LT(r.rms_mm, 1.0) << "ankles " << ankles << " trial " << trial;
      EXPECT_LT(r.max_mm, 2.0);
      EXPECT_NEAR(r.rms_mm, Rms(model.ComputeEndpoints(r.state), target), 1e-9);
      for (int i = 0; i < r.state.size(); ++i) {
        EXPECT_GE(r.state[i], model.lower_limits()[i]);
        EXPECT_LE(r.state[i], model.upper_limits()[i]);
      }
    }
  }
}

TEST(Ik, FitStateKeepsJointLimitsAndSkipsMissingEndpoints) {
  BodyDimensions d;
  KinematicSkeleton model(d);
  const State truth = model.DefaultPose();
  Endpoints target = model.ComputeEndpoints(truth);
  // A hyperextended right knee: the ankle 30 degrees in front of a vertical thigh needs a
  // negative knee angle or a hip twist of 180 degrees, both outside the limits.
  const Eigen::Vector3d knee = target.col(kRightLowerLegProximal);
  target.col(kRightLowerLegDistal) =
      knee + d.lower_leg_length * Eigen::Vector3d(0, std::sin(M_PI / 6), -std::cos(M_PI / 6));
  target.col(kHeadDistal).setConstant(std::nan(""));  // missing: no residual
  const IkResult r = FitState(model, target, truth);
  const int hinge = model.links()[kRightLowerLeg].dof_offset;
  const int hip = model.links()[kRightUpperLeg].dof_offset;
  EXPECT_GE(r.state[hinge], 0.0);
  for (int k = 0; k < 3; ++k) {
    EXPECT_GE(r.state[hip + k], model.lower_limits()[hip + k]);
    EXPECT_LE(r.state[hip + k], model.upper_limits()[hip + k]);
  }
  EXPECT_TRUE(std::isfinite(r.rms_mm));
  EXPECT_GT(r.max_mm, 50);  // the unreachable ankle
}

TEST(Ik, FitDimensionsRecoversKnownDimensions) {
  BodyDimensions truth;
  truth.torso_length = 480;
  truth.head_length = 230;
  truth.shoulder_half_width = 170;
  truth.shoulder_height = 440;
  truth.hip_half_width = 85;
  truth.hip_drop = 70;
  truth.upper_arm_length = 300;
  truth.lower_arm_length = 250;
  truth.upper_leg_length = 450;
  truth.lower_leg_length = 410;
  KinematicSkeleton model(truth);
  std::mt19937 rng(3);
  std::vector<Endpoints> frames;
  for (int k = 0; k < 15; ++k) frames.push_back(model.ComputeEndpoints(RandomPose(model, &rng)));
  frames[4].col(kHeadDistal).setConstant(std::nan(""));  // a missing marker is skipped
  BodyDimensions base;
  base.foot_length = 123;
  base.ankles = true;
  const BodyDimensions d = FitDimensions(frames, base);
  EXPECT_NEAR(d.torso_length, truth.torso_length, 1e-6);
  EXPECT_NEAR(d.head_length, truth.head_length, 1e-6);
  EXPECT_NEAR(d.shoulder_half_width, truth.shoulder_half_width, 1e-6);
  EXPECT_NEAR(d.shoulder_height, truth.shoulder_height, 1e-6);
  EXPECT_NEAR(d.hip_half_width, truth.hip_half_width, 1e-6);
  EXPECT_NEAR(d.hip_drop, truth.hip_drop, 1e-6);
  EXPECT_NEAR(d.upper_arm_length, truth.upper_arm_length, 1e-6);
  EXPECT_NEAR(d.lower_arm_length, truth.lower_arm_length, 1e-6);
  EXPECT_NEAR(d.upper_leg_length, truth.upper_leg_length, 1e-6);
  EXPECT_NEAR(d.lower_leg_length, truth.lower_leg_length, 1e-6);
  EXPECT_EQ(d.foot_length, 123);
  EXPECT_TRUE(d.ankles);
}

TEST(Ik, FitSequenceFollowsASyntheticMotionFromARoughGuess) {
  KinematicSkeleton model{BodyDimensions()};
  std::mt19937 rng(11);
  const State a = RandomPose(model, &rng);
  State b = RandomPose(model, &rng);
  b.head<3>() = a.head<3>() + Eigen::Vector3d(300, -200, 0);
  b[3] = a[3] + 0.5;  // keep the yaw change moderate
  std::vector<Endpoints> frames;
  for (int k = 0; k < 12; ++k) {
    const double t = k / 11.0;
    frames.push_back(model.ComputeEndpoints((1 - t) * a + t * b));
  }
  // The neutral pose at the origin facing +y: far from the first frame's position and yaw.
  const std::vector<IkResult> results = FitSequence(model, frames, model.DefaultPose());
  ASSERT_EQ(results.size(), frames.size());
  for (size_t k = 0; k < results.size(); ++k) EXPECT_LT(results[k].rms_mm, 1.0) << "frame " << k;
}

using testing::SharedFile;

// The real CMU walk (120 Hz) resampled to HumanEva's 60 Hz: one second from frame 1 (frame 0 is
// the conversion's reference pose). The limb endpoints follow the clip to a few mm; the torso
// cannot: the model's torso is one rigid body, while the clip has a three-joint spine (the
// shoulders tilt and turn against the hips). Measured (60 frames, pelvis = middle of the hip
// joints): rms 7.2 mm over all endpoints and frames, worst frame 8.0 mm, largest endpoint error
// 20.9 mm; per endpoint the rms is 11-14 mm at the neck and shoulders, 6-7.5 at the pelvis and
// hips, 1.4-5.4 at the elbows, wrists, knees, ankles and the top of the head. (With the root
// "Hips" as the pelvis, 76 mm behind the hip line, it was 14.6 mm rms and 44 at the pelvis.)
// The bounds below leave a margin over those numbers.
TEST(Ik, FitsTheCmuWalk) {
  const std::string path = SharedFile("cmu-walk/12_03_walk.bvh");
  if (path.empty()) {
    GTEST_SKIP() << "../shared/data/cmu-walk/12_03_walk.bvh not found (set MOCAP_SHARED_DATA)";
  }
  const BvhClip clip = ReadBvh(path);
  const BvhFrameConvention convention(kCmuUnitMm);
  const EndpointJointMap map = DefaultEndpointMap(clip);
  std::vector<Endpoints> frames;
  for (double f : ResampleFrames(clip, 1, 60, 60)) {
    frames.push_back(BvhEndpoints(clip, f, convention, map));
  }
  const BodyDimensions d = FitDimensions(frames, BodyDimensions());
  KinematicSkeleton model(d);
  const std::vector<IkResult> results = FitSequence(model, frames, model.DefaultPose());
  double sum = 0, worst_rms = 0, worst = 0;
  for (const IkResult& r : results) {
    sum += r.rms_mm * r.rms_mm;
    worst_rms = std::max(worst_rms, r.rms_mm);
    worst = std::max(worst, r.max_mm);
  }
  const double rms = std::sqrt(sum / results.size());
  std::printf("IK residual rms per endpoint (mm):");
  for (int e = 0; e < kNumEndpoints; ++e) {
    double se = 0;
    for (size_t k = 0; k < results.size(); ++k) {
      se += (model.ComputeEndpoints(results[k].state).col(e) - frames[k].col(e)).squaredNorm();
    }
    const double rms_e = std::sqrt(se / results.size());
    std::printf(" %s %.1f", EndpointName(e), rms_e);
    const bool torso_joint = e == kTorsoProximal || e == kTorsoDistal || e == kHeadProximal ||
                             e == kLeftUpperArmProximal || e == kRightUpperArmProximal ||
                             e == kLeftUpperLegProximal || e == kRightUpperLegProximal;
    EXPECT_LT(rms_e, torso_joint ? 17.0 : 7.0) << EndpointName(e);
  }
  std::printf("\n");
  std::printf(
      "CMU 12_03 walk, 60 frames at 60 Hz: torso %.0f head %.0f shoulders %.0f/%.0f "
      "hips %.0f/%.0f arms %.0f/%.0f legs %.0f/%.0f mm\n",
      d.torso_length, d.head_length, d.shoulder_half_width, d.shoulder_height, d.hip_half_width,
      d.hip_drop, d.upper_arm_length, d.lower_arm_length, d.upper_leg_length, d.lower_leg_length);
  std::printf("IK residual: rms %.2f mm (worst frame %.2f), max %.2f mm\n", rms, worst_rms, worst);
  EXPECT_LT(rms, 9.0);
  EXPECT_LT(worst_rms, 10.0);
  EXPECT_LT(worst, 30.0);
  // The fitted dimensions are the clip's: e.g. CMU's short forearm (LeftHand offset 150 mm).
  EXPECT_NEAR(d.lower_arm_length, 155, 5);
  EXPECT_NEAR(d.head_length, 308, 5);
}

// The chest's spine joint (skeleton.h) against the rigid torso on the extended benchmark's clips,
// as it resamples them (75 frames at 60 Hz): the running clip and the punches of Boxing_Toes.
// Measured (mean over frames of the rms miss of the clip's endpoints): the run 10.2 -> 4.8 mm,
// the punches 20.3 -> 9.7 mm; the bounds leave a margin.
double MeanIkRms(const std::vector<Endpoints>& frames, bool chest) {
  BodyDimensions base;
  base.ankles = true;
  base.chest = chest;
  BodyDimensions d = FitDimensions(frames, base);
  d.chest_height = 0.4 * d.torso_length;
  const KinematicSkeleton model(d);
  double sum = 0;
  for (const IkResult& r : FitSequence(model, frames, model.DefaultPose())) sum += r.rms_mm;
  return sum / frames.size();
}

TEST(Ik, TheChestFitsTheBenchmarksClipsCloserThanTheRigidTorso) {
  struct Clip {
    std::string path;
    double unit_mm;
    int first;
  };
  const std::vector<Clip> clips = {{SharedFile("cmu-fast/38_03_run.bvh"), kCmuUnitMm, 31},
                                   {"/usr/share/assimp/models/BVH/Boxing_Toes.bvh", 10, 526}};
  int fitted = 0;
  for (const Clip& c : clips) {
    if (c.path.empty() || !std::ifstream(c.path).good()) continue;  // absent: skipped below
    const BvhClip clip = ReadBvh(c.path);
    const BvhFrameConvention convention(c.unit_mm);
    const EndpointJointMap map = DefaultEndpointMap(clip);
    std::vector<Endpoints> frames;
    for (double f : ResampleFrames(clip, c.first, 75, 60)) {
      frames.push_back(BvhEndpoints(clip, f, convention, map));
    }
    const double rigid = MeanIkRms(frames, false), chest = MeanIkRms(frames, true);
    std::printf("%s: IK rms %.1f mm rigid, %.1f mm with the chest\n", c.path.c_str(), rigid, chest);
    EXPECT_LT(chest, 0.6 * rigid) << c.path;
    ++fitted;
  }
  if (fitted == 0) GTEST_SKIP() << "neither ../shared/data/cmu-fast nor assimp-testmodels found";
}

}  // namespace
}  // namespace mocap
