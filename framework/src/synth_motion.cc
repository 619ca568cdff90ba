#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "synth_internal.h"

namespace mocap::synth_internal {

SkeletonLinks FindSkeletonLinks(const BodyModel& model) {
  auto find = [&model](const std::string& name, int dofs, bool optional) {
    const int link = model.LinkIndex(name);
    if (link < 0) {
      if (optional) return -1;
      throw std::invalid_argument("synth: the body model has no link '" + name +
                                  "' (the motions drive the skeleton of skeleton.h)");
    }
    if (model.links()[link].dof_count != dofs) {
      throw std::invalid_argument(
          "synth: link '" + name + "' has " + std::to_string(model.links()[link].dof_count) +
          " degrees of freedom, the motions expect " + std::to_string(dofs));
    }
    return link;
  };
  SkeletonLinks l;
  l.torso = find("torso", 6, false);
  l.head = find("head", 3, false);
  const char* sides[2] = {"left", "right"};
  for (int s = 0; s < 2; ++s) {
    const std::string side = sides[s];
    l.upper_arm[s] = find(side + "_upper_arm", 3, false);
    l.lower_arm[s] = find(side + "_lower_arm", 1, false);
    l.upper_leg[s] = find(side + "_upper_leg", 3, false);
    l.lower_leg[s] = find(side + "_lower_leg", 1, false);
    l.foot[s] = find(side + "_foot", 1, true);
  }
  return l;
}

namespace {

// One limb's joint angles (rad) in the left side's terms; the right side is mirrored at the
// sagittal plane x = 0, which maps an Euler ZXY block (a, b, c) to (-a, b, -c). For a hanging
// limb twist > 0 is an external rotation, flexion > 0 swings forward (+y), abduction > 0 moves
// away from the body; hinge is elbow/knee flexion.
struct Limb {
  double twist = 0, flexion = 0, abduction = 0, hinge = 0;
};

struct Pose {
  double x = 0, y = 0;  // pelvis position over the floor, mm (its height follows the legs)
  double yaw = 0;       // torso heading: the body faces (-sin yaw, cos yaw)
  double lean_forward = 0, roll_right = 0;         // torso tilt, rad
  Eigen::Vector3d head = Eigen::Vector3d::Zero();  // head Euler block (b > 0 tilts back)
  Limb arm[2], leg[2];                             // [0] left, [1] right
};

// Height of the lowest ankle endpoint over the floor: about the ankle's radius, so the end of
// the shank touches the floor.
constexpr double kAnkleHeightMm = 40.0;

State PoseToState(const BodyModel& model, const SkeletonLinks& l, const Pose& p) {
  State x = model.DefaultPose();  // links the motions do not drive (feet) stay neutral
  const auto& links = model.links();
  double* torso = x.data() + links[l.torso].dof_offset;
  torso[0] = p.x;
  torso[1] = p.y;
  torso[2] = 0;
  torso[3] = p.yaw;
  torso[4] = -p.lean_forward;  // rotation about x tilts the torso's top towards -y
  torso[5] = p.roll_right;
  double* head = x.data() + links[l.head].dof_offset;
  for (int k = 0; k < 3; ++k) head[k] = p.head[k];
  for (int s = 0; s < 2; ++s) {
    const double mirror = s == 0 ? 1.0 : -1.0;
    auto set_limb = [&](int upper, int lower, const Limb& limb) {
      double* q = x.data() + links[upper].dof_offset;
      q[0] = mirror * limb.twist;
      q[1] = limb.flexion;
      q[2] = mirror * limb.abduction;
      x[links[lower].dof_offset] = limb.hinge;
    };
    set_limb(l.upper_arm[s], l.lower_arm[s], p.arm[s]);
    set_limb(l.upper_leg[s], l.lower_leg[s], p.leg[s]);
    if (l.foot[s] >= 0) x[links[l.foot[s]].dof_offset] = 0;
  }
  model.ReflectIntoLimits(&x);
  // The root translation moves every endpoint by the same amount, so one evaluation suffices.
  const Endpoints e = model.ComputeEndpoints(x);
  const double lowest = std::min(e(2, kLeftLowerLegDistal), e(2, kRightLowerLegDistal));
  torso[2] = kAnkleHeightMm - lowest;
  return x;
}

// A smooth bump: 0 outside [0, width], sin^2 inside.
double Pulse(double u, double width) {
  if (u <= 0 || u >= width) return 0;
  const double s = std::sin(kPi * u / width);
  return s * s;
}

// 0..1, starting at 0: a slow raise-and-lower cycle.
double Cycle(double t, double period, double phase = 0) {
  return 0.5 - 0.5 * std::cos(kTwoPi * t / period + phase);
}

double PositivePow(double v, double e) { return v > 0 ? std::pow(v, e) : 0.0; }

// A procedural gait along a circle around the origin (counter-clockwise), so the subject turns
// continuously and stays inside the camera ring.
Pose WalkPose(double t) {
  constexpr double kPeriod = 1.05;  // s per stride (two steps)
  constexpr double kSpeed = 1300;   // mm/s
  constexpr double kRadius = 1400;  // mm; walk circle
  constexpr double kStart = 0.3;    // rad; starting azimuth on the circle
  const double phase = kTwoPi * t / kPeriod;
  const double theta = kStart + kSpeed * t / kRadius;
  Pose p;
  p.x = kRadius * std::cos(theta);
  p.y = kRadius * std::sin(theta);
  // Facing the tangent (-sin theta, cos theta) is yaw theta; the pelvis rotates with the stride.
  p.yaw = theta + 0.06 * std::sin(phase);
  p.lean_forward = 0.05;
  // Leaning into the (left) turn, plus the sway over the stance leg.
  p.roll_right = -0.03 + 0.03 * std::sin(phase);
  p.head = Eigen::Vector3d(-0.06 * std::sin(phase), -0.04, 0.0);
  for (int s = 0; s < 2; ++s) {
    const double ph = phase + s * kPi;  // the right side half a stride later
    Limb& leg = p.leg[s];
    leg.flexion = 0.44 * std::sin(ph);  // +-25 degrees
    leg.abduction = 0.03;
    // Swing: the knee peaks (~60 degrees) early in the swing, while the hip passes neutral
    // moving forward; a small loading bump after heel strike (maximal hip flexion).
    leg.hinge = 0.08 + 0.97 * PositivePow(std::cos(ph + 0.3), 3) +
                0.18 * PositivePow(std::cos(ph - 2.2), 4);
    Limb& arm = p.arm[s];
    arm.flexion = -0.35 * std::sin(ph);  // opposite to the leg of the same side
    arm.abduction = 0.12;                // clear of the torso
    arm.twist = 0.05;
    arm.hinge = 0.39 - 0.13 * std::sin(ph);  // 15..30 degrees, more when swinging forward
  }
  return p;
}

// Standing, arms raising and waving in varied 3-DOF shoulder motions, slight torso turns.
Pose GesturesPose(double t) {
  Pose p;
  p.x = 150;
  p.y = -100;
  p.yaw = 0.5 + 0.35 * std::sin(kTwoPi * t / 6.5) + 0.15 * std::sin(kTwoPi * t / 2.7);
  p.lean_forward = 0.03 + 0.04 * std::sin(kTwoPi * t / 4.1);
  p.roll_right = 0.04 * std::sin(kTwoPi * t / 3.3);
  p.head =
      Eigen::Vector3d(0.3 * std::sin(kTwoPi * t / 4.7), -0.1 + 0.1 * std::sin(kTwoPi * t / 3.1),
                      0.08 * std::sin(kTwoPi * t / 2.5));
  for (int s = 0; s < 2; ++s) {
    p.leg[s].flexion = 0.04;
    p.leg[s].abduction = 0.07;
    // Weight shifting from one leg to the other.
    p.leg[s].hinge = 0.06 + 0.12 * Cycle(t, 3.3, s * kPi);
  }
  // Left arm: raised sideways (up to ~130 degrees) and waved with the elbow while up.
  const double raise = Cycle(t, 3.7);
  Limb& left = p.arm[0];
  left.abduction = 0.2 + 2.1 * raise;
  left.flexion = 0.2 + 0.3 * std::sin(kTwoPi * t / 2.3 + 1.0);
  left.twist = 0.4 * std::sin(kTwoPi * t / 5.1);
  left.hinge = 0.25 + 0.5 * raise + 0.45 * raise * (0.5 + 0.5 * std::sin(kTwoPi * 1.6 * t));
  // Right arm: reaching forward and out, with its own rhythm.
  const double reach = Cycle(t, 4.3, 2.0);
  Limb& right = p.arm[1];
  right.flexion = 0.15 + 1.3 * reach;
  right.abduction = 0.15 + 0.6 * Cycle(t, 2.9);
  right.twist = 0.5 * std::sin(kTwoPi * t / 3.3);
  right.hinge = 0.3 + 1.2 * Cycle(t, 1.9, 0.5);
  return p;
}

// A guard with alternating punches (jab, cross), torso twists and small steps.
Pose BoxingPose(double t) {
  constexpr double kCombo = 1.2;   // s; a jab, then a cross half a combo later
  constexpr double kPunch = 0.35;  // s per punch
  const double left_punch = Pulse(std::fmod(t, kCombo), kPunch);
  const double right_punch = Pulse(std::fmod(t + kCombo / 2, kCombo), kPunch);
  Pose p;
  const double heading = 0.9 + 0.25 * std::sin(kTwoPi * t / 7.0);
  // Shuffling forward/back and sideways in the body's own frame.
  const double forward = 80 * std::sin(kTwoPi * t / 1.7);
  const double sideways = 50 * std::sin(kTwoPi * t / 2.9);
  p.x = -std::sin(heading) * forward + std::cos(heading) * sideways;
  p.y = std::cos(heading) * forward + std::sin(heading) * sideways;
  // The cross turns the torso left (yaw up), the jab a little right.
  p.yaw = heading + 0.3 * right_punch - 0.15 * left_punch;
  p.lean_forward = 0.12 + 0.05 * right_punch;
  p.roll_right = 0.03 * std::sin(kTwoPi * t / 1.7);
  p.head = Eigen::Vector3d(-0.2 * right_punch + 0.1 * left_punch, -0.15, 0.0);
  // Left foot forward, knees bent; a step lifts one foot now and then.
  const double step_left = Pulse(std::fmod(t, 1.7), 0.4);
  const double step_right = Pulse(std::fmod(t + 0.85, 1.7), 0.4);
  const double bounce = 0.06 * std::sin(kTwoPi * t / 0.45);
  p.leg[0].flexion = 0.3 + 0.25 * step_left;
  p.leg[0].abduction = 0.1;
  p.leg[0].hinge = 0.35 + bounce + 0.5 * step_left;
  p.leg[1].flexion = -0.15 + 0.25 * step_right;
  p.leg[1].abduction = 0.1;
  p.leg[1].twist = 0.2;
  p.leg[1].hinge = 0.3 + bounce + 0.5 * step_right;
  // Guard: upper arms forward, elbows folded so the fists are at the chin; a punch flexes the
  // shoulder to horizontal and extends the elbow.
  const double punch[2] = {left_punch, right_punch};
  for (int s = 0; s < 2; ++s) {
    Limb& arm = p.arm[s];
    arm.flexion = 0.55 + 0.95 * punch[s];
    arm.abduction = 0.2 - 0.1 * punch[s];
    arm.twist = -0.3 + 0.15 * punch[s];  // internal rotation brings the fists to the midline
    arm.hinge = 2.1 - 2.0 * punch[s];
  }
  return p;
}

// Standing still, arms hanging, weight on both legs: only a postural sway of the pelvis (a few
// mm at 0.2-0.4 Hz, as in quiet standing) and slow, tiny drifts of the head and the arms. The
// joints move well below 1 mm per frame at 60 Hz: what a tracker estimates beyond that is jitter.
Pose StandPose(double t) {
  Pose p;
  p.x = 100 + 4 * std::sin(kTwoPi * t / 4.3);
  p.y = -50 + 6 * std::sin(kTwoPi * t / 3.1 + 0.7);
  p.yaw = 0.6 + 0.01 * std::sin(kTwoPi * t / 5.3);
  p.lean_forward = 0.02 + 0.005 * std::sin(kTwoPi * t / 3.1 + 0.7);
  p.roll_right = 0.004 * std::sin(kTwoPi * t / 4.3);
  p.head = Eigen::Vector3d(0.02 * std::sin(kTwoPi * t / 6.1), -0.05, 0.0);
  for (int s = 0; s < 2; ++s) {
    p.leg[s].flexion = 0.02;
    p.leg[s].abduction = 0.06;
    p.leg[s].hinge = 0.05;
    Limb& arm = p.arm[s];
    arm.abduction = 0.18 + 0.01 * std::sin(kTwoPi * t / 4.7 + s);
    arm.flexion = 0.05 + 0.01 * std::sin(kTwoPi * t / 3.7 + 2 * s);
    arm.twist = 0.1;
    arm.hinge = 0.25;
  }
  return p;
}

}  // namespace

const std::vector<std::string>& MotionNames() {
  static const std::vector<std::string> kNames = {"walk", "gestures", "boxing", "stand"};
  return kNames;
}

State MotionState(const BodyModel& model, const SkeletonLinks& links, const std::string& motion,
                  double t) {
  if (motion == "walk") return PoseToState(model, links, WalkPose(t));
  if (motion == "gestures") return PoseToState(model, links, GesturesPose(t));
  if (motion == "boxing") return PoseToState(model, links, BoxingPose(t));
  if (motion == "stand") return PoseToState(model, links, StandPose(t));
  throw std::invalid_argument("synth: unknown motion '" + motion +
                              "' (expected walk, gestures, boxing or stand)");
}
}  // namespace mocap::synth_internal

namespace mocap {

using namespace synth_internal;

State SynthMotionState(const SkeletonBodyModel& model, const std::string& motion,
                       double t_seconds) {
  return MotionState(model, FindSkeletonLinks(model), motion, t_seconds);
}

}  // namespace mocap
