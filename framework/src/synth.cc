#include "mocap/synth.h"

#include "mocap/bvh.h"
#include "mocap/ik.h"
#include "mocap/skinned_mesh.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <cmath>
#include <cstdint>
#include <limits>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>
#include <system_error>
#include <string>
#include <vector>

#include "mocap/sequence.h"

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2 * kPi;

// ---- Deterministic randomness ------------------------------------------------------------------
//
// Every random quantity is a function of (seed, purpose, frame, camera) through a hash, never of
// a generator shared between threads, so the output does not depend on the scheduling.

// The SplitMix64 finaliser: nearby inputs (frame n and n + 1) give unrelated outputs.
uint64_t Mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

uint64_t Hash(uint64_t a, uint64_t b = 0, uint64_t c = 0, uint64_t d = 0) {
  return Mix(Mix(Mix(Mix(a) ^ b) ^ c) ^ d);
}

// Purposes, so that the room, the clothes and the noise of one seed are independent streams.
enum Salt : uint64_t {
  kSaltRoom = 0x100,
  kSaltClothes = 0x200,
  kSaltFrameNoise = 0x300,
  kSaltBackgroundNoise = 0x400,
  kSaltTiles = 0x500,
};

// Uniform in [0, 1) from a hash value.
double HashUnit(uint64_t h) { return static_cast<double>(Mix(h) >> 11) * 0x1.0p-53; }

// Layout randomness. std::mt19937_64's output is fixed by the standard (the <random>
// distributions are not), so the same seed builds the same room with every standard library.
class Random {
 public:
  explicit Random(uint64_t seed) : engine_(seed) {}
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Inclusive range.
  int Int(int lo, int hi) { return std::min(hi, lo + static_cast<int>(Uniform() * (hi - lo + 1))); }
  bool Chance(double p) { return Uniform() < p; }

 private:
  std::mt19937_64 engine_;
};

// ---- Colours (cv::Vec3f BGR, 0..255) -----------------------------------------------------------

cv::Vec3f Rgb(double r, double g, double b) {
  return cv::Vec3f(static_cast<float>(b), static_cast<float>(g), static_cast<float>(r));
}

// h, s, v in [0, 1].
cv::Vec3f Hsv(double h, double s, double v) {
  h = (h - std::floor(h)) * 6.0;
  const int i = std::min(5, static_cast<int>(h));
  const double f = h - i;
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = 0, g = 0, b = 0;
  switch (i) {
    case 0:
      r = v, g = t, b = p;
      break;
    case 1:
      r = q, g = v, b = p;
      break;
    case 2:
      r = p, g = v, b = t;
      break;
    case 3:
      r = p, g = q, b = v;
      break;
    case 4:
      r = t, g = p, b = v;
      break;
    default:
      r = v, g = p, b = q;
      break;
  }
  return Rgb(255 * r, 255 * g, 255 * b);
}

cv::Vec3f RandomColor(Random* rng, double s_lo, double s_hi, double v_lo, double v_hi) {
  const double h = rng->Uniform();
  const double s = rng->Uniform(s_lo, s_hi);
  const double v = rng->Uniform(v_lo, v_hi);
  return Hsv(h, s, v);
}

cv::Vec3f Mixed(const cv::Vec3f& a, const cv::Vec3f& b, double t) {
  return a * static_cast<float>(1 - t) + b * static_cast<float>(t);
}

// ---- Motions -----------------------------------------------------------------------------------

// The skeleton links by name (skeleton.h), [0] left, [1] right; feet are optional.
struct SkeletonLinks {
  int torso = -1, head = -1;
  int upper_arm[2] = {-1, -1}, lower_arm[2] = {-1, -1};
  int upper_leg[2] = {-1, -1}, lower_leg[2] = {-1, -1};
  int foot[2] = {-1, -1};
};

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

const std::vector<std::string>& MotionNames() {
  static const std::vector<std::string> kNames = {"walk", "gestures", "boxing"};
  return kNames;
}

State MotionState(const BodyModel& model, const SkeletonLinks& links, const std::string& motion,
                  double t) {
  if (motion == "walk") return PoseToState(model, links, WalkPose(t));
  if (motion == "gestures") return PoseToState(model, links, GesturesPose(t));
  if (motion == "boxing") return PoseToState(model, links, BoxingPose(t));
  throw std::invalid_argument("synth: unknown motion '" + motion +
                              "' (expected walk, gestures or boxing)");
}

// ---- The room ----------------------------------------------------------------------------------
//
// A box-shaped room, its floor and walls textured, with furniture (axis-aligned boxes) and the
// other cameras' tripods, ray-cast once per camera. Everything stands outside the camera ring,
// so nothing comes between a camera and the subject (a depth test keeps the body behind
// anything that would anyway).

struct WallDecor {
  enum Kind { kPoster, kWindow, kDoor, kBlob, kBoard } kind;
  int wall;               // 0: x = x0, 1: x = x1, 2: y = y0, 3: y = y1
  double u0, u1, z0, z1;  // extent along the wall (u = y for walls 0, 1; x for 2, 3) and height
  cv::Vec3f color, color2;
  double period;  // stripe period (posters), mm
};

struct Furniture {
  Eigen::Vector3d lo, hi;
  cv::Vec3f color, color2;
  enum Kind { kPlain, kShelf, kStriped } kind;
  int camera;  // the tripod of this camera (not drawn in its own view), -1 for furniture
};

struct FloorStripe {
  Eigen::Vector2d a, b;
  double half_width;
  cv::Vec3f color;
};

struct Room {
  uint64_t seed = 0;
  double x0 = 0, x1 = 0, y0 = 0, y1 = 0, ceiling = 0;
  double tile = 500, grout_half = 6;
  cv::Vec3f tile_a, tile_b, grout;
  cv::Vec3f wall[4], skirting, rail, ceiling_color, lamp;
  Eigen::Vector2d rug_center = Eigen::Vector2d::Zero();
  double rug_cos = 1, rug_sin = 0, rug_half_u = 0, rug_half_v = 0;
  cv::Vec3f rug_a, rug_b;
  std::vector<WallDecor> decor;
  std::vector<Furniture> furniture;
  std::vector<FloorStripe> stripes;
};

// The shade of a surface lit by the options' directional light (the direction is the unit
// vector towards it; also the direction the floor shadow is cast along, so the body's shadow
// falls a metre or so from its feet by default).
struct Lighting {
  explicit Lighting(const SynthOptions::Light& l)
      : direction(l.direction.normalized()),
        ambient(static_cast<float>(l.ambient)),
        diffuse(static_cast<float>(l.diffuse)),
        shadow(static_cast<float>(l.shadow)) {}
  float Lambert(const Eigen::Vector3d& normal) const {
    return ambient + diffuse * static_cast<float>(std::max(0.0, normal.dot(direction)));
  }
  Eigen::Vector3d direction;
  float ambient, diffuse, shadow;
};

// The closest point of a box's footprint to the origin, mm.
double FootprintDistance(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const double dx = std::max({lo.x(), -hi.x(), 0.0});
  const double dy = std::max({lo.y(), -hi.y(), 0.0});
  return std::hypot(dx, dy);
}

Room MakeRoom(const SynthOptions& o, const std::vector<Camera>& cameras) {
  Room room;
  room.seed = Hash(static_cast<uint64_t>(o.seed), kSaltRoom);
  Random rng(room.seed);
  const double ring = o.camera_distance_mm;
  const double half = std::max(6500.0, ring + 2200.0);
  room.x0 = -(half + rng.Uniform(0, 900));
  room.x1 = half + rng.Uniform(0, 900);
  room.y0 = -(half + rng.Uniform(0, 900));
  room.y1 = half + rng.Uniform(0, 900);
  room.ceiling = std::max(2800.0, o.camera_height_mm + 900.0) + rng.Uniform(0, 500);

  room.tile = rng.Uniform(400, 700);
  room.grout_half = rng.Uniform(4, 9);
  room.tile_a = RandomColor(&rng, 0.05, 0.35, 0.45, 0.7);
  room.tile_b = rng.Chance(0.5) ? Mixed(room.tile_a, Rgb(255, 255, 255), 0.3)
                                : RandomColor(&rng, 0.05, 0.3, 0.4, 0.7);
  room.grout = room.tile_a * 0.55f;
  for (cv::Vec3f& w : room.wall) w = RandomColor(&rng, 0.05, 0.35, 0.55, 0.85);
  room.skirting = RandomColor(&rng, 0.3, 0.6, 0.25, 0.4);
  room.rail = RandomColor(&rng, 0.2, 0.5, 0.35, 0.6);
  room.ceiling_color = Rgb(205, 205, 200);
  room.lamp = Rgb(250, 250, 240);

  room.rug_center = Eigen::Vector2d(rng.Uniform(-700, 700), rng.Uniform(-700, 700));
  const double rug_yaw = rng.Uniform(0, kPi);
  room.rug_cos = std::cos(rug_yaw);
  room.rug_sin = std::sin(rug_yaw);
  room.rug_half_u = rng.Uniform(900, 1600);
  room.rug_half_v = rng.Uniform(700, 1300);
  room.rug_a = RandomColor(&rng, 0.4, 0.8, 0.35, 0.7);
  room.rug_b = RandomColor(&rng, 0.3, 0.7, 0.3, 0.8);

  auto wall_length = [&room](int wall) {
    return wall < 2 ? std::make_pair(room.y0, room.y1) : std::make_pair(room.x0, room.x1);
  };
  for (int wall = 0; wall < 4; ++wall) {
    const auto [lo, hi] = wall_length(wall);
    const int count = rng.Int(6, 10);
    for (int i = 0; i < count; ++i) {
      WallDecor d;
      d.wall = wall;
      d.color = RandomColor(&rng, 0.3, 0.9, 0.3, 0.9);
      d.color2 = RandomColor(&rng, 0.2, 0.9, 0.2, 0.95);
      d.period = rng.Uniform(40, 200);
      const double kind = rng.Uniform();
      double width, height, z0;
      if (kind < 0.35) {
        d.kind = WallDecor::kPoster;
        width = rng.Uniform(400, 1500), height = rng.Uniform(400, 1200);
        z0 = rng.Uniform(800, 1700);
      } else if (kind < 0.5) {
        d.kind = WallDecor::kWindow;
        width = rng.Uniform(1000, 2000), height = rng.Uniform(900, 1400);
        z0 = rng.Uniform(900, 1200);
      } else if (kind < 0.62) {
        d.kind = WallDecor::kDoor;
        width = rng.Uniform(850, 1000), height = 2050;
        z0 = 0;
        d.color = RandomColor(&rng, 0.3, 0.6, 0.3, 0.6);
      } else if (kind < 0.85) {
        d.kind = WallDecor::kBlob;
        width = rng.Uniform(300, 1200), height = rng.Uniform(300, 1000);
        z0 = rng.Uniform(0, 2000);
      } else {
        d.kind = WallDecor::kBoard;
        width = rng.Uniform(1200, 2500), height = rng.Uniform(800, 1200);
        z0 = rng.Uniform(800, 1100);
      }
      const double u = rng.Uniform(lo + width / 2, hi - width / 2);
      d.u0 = u - width / 2;
      d.u1 = u + width / 2;
      d.z0 = z0;
      d.z1 = std::min(room.ceiling - 50, z0 + height);
      room.decor.push_back(d);
    }
  }

  // Furniture between the camera ring and the walls (its footprint at least 500 mm outside the
  // ring, so it is never between a camera and the subject), often against a wall.
  const int furniture = rng.Int(10, 16);
  for (int i = 0, attempts = 0; i < furniture && attempts < 400; ++attempts) {
    Furniture f;
    const double sx = rng.Uniform(400, 1800), sy = rng.Uniform(300, 900);
    const double height = rng.Uniform(300, 2200);
    const bool along_x = rng.Chance(0.5);
    const double wx = along_x ? sx : sy, wy = along_x ? sy : sx;
    double cx = rng.Uniform(room.x0 + wx / 2, room.x1 - wx / 2);
    double cy = rng.Uniform(room.y0 + wy / 2, room.y1 - wy / 2);
    if (rng.Chance(0.5)) {
      // Against the nearest wall.
      const double gaps[4] = {cx - room.x0, room.x1 - cx, cy - room.y0, room.y1 - cy};
      const int wall = static_cast<int>(std::min_element(gaps, gaps + 4) - gaps);
      if (wall == 0) cx = room.x0 + wx / 2 + 5;
      if (wall == 1) cx = room.x1 - wx / 2 - 5;
      if (wall == 2) cy = room.y0 + wy / 2 + 5;
      if (wall == 3) cy = room.y1 - wy / 2 - 5;
    }
    f.lo = Eigen::Vector3d(cx - wx / 2, cy - wy / 2, 0);
    f.hi = Eigen::Vector3d(cx + wx / 2, cy + wy / 2, height);
    if (FootprintDistance(f.lo, f.hi) < ring + 500) continue;
    const double kind = rng.Uniform();
    f.kind = kind < 0.3 ? Furniture::kShelf : kind < 0.5 ? Furniture::kStriped : Furniture::kPlain;
    f.color = RandomColor(&rng, 0.1, 0.8, 0.25, 0.85);
    f.color2 = RandomColor(&rng, 0.2, 0.9, 0.2, 0.9);
    f.camera = -1;
    room.furniture.push_back(f);
    ++i;
  }
  // The other cameras on their tripods: thin, dark, strongly edged clutter.
  for (size_t c = 0; c < cameras.size(); ++c) {
    const Eigen::Vector3d eye = cameras[c].Center();
    Furniture pole, head;
    pole.lo = Eigen::Vector3d(eye.x() - 22, eye.y() - 22, 0);
    pole.hi = Eigen::Vector3d(eye.x() + 22, eye.y() + 22, std::max(0.0, eye.z() - 70));
    head.lo = eye - Eigen::Vector3d(90, 90, 70);
    head.hi = eye + Eigen::Vector3d(90, 90, 70);
    pole.kind = head.kind = Furniture::kPlain;
    pole.color = Rgb(45, 45, 50);
    head.color = Rgb(30, 30, 35);
    pole.color2 = head.color2 = Rgb(0, 0, 0);
    pole.camera = head.camera = static_cast<int>(c);
    room.furniture.push_back(pole);
    room.furniture.push_back(head);
  }
  // Tape marks and cables on the floor.
  const int stripes = rng.Int(3, 6);
  for (int i = 0; i < stripes; ++i) {
    FloorStripe s;
    s.a = Eigen::Vector2d(rng.Uniform(room.x0, room.x1), rng.Uniform(room.y0, room.y1));
    const double angle = rng.Uniform(0, kTwoPi), length = rng.Uniform(1500, 6000);
    s.b = s.a + length * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    s.half_width = rng.Uniform(10, 35);
    const double which = rng.Uniform();
    s.color = which < 0.33   ? Rgb(235, 235, 225)
              : which < 0.66 ? Rgb(230, 200, 40)
                             : Rgb(30, 30, 30);
    room.stripes.push_back(s);
  }
  return room;
}

double SegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                       const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - a - t * ab).norm();
}

// Distance of `v` to the nearest multiple of `period`.
double GridDistance(double v, double period) {
  const double f = v / period - std::floor(v / period);
  return std::min(f, 1 - f) * period;
}

cv::Vec3f FloorColor(const Room& r, double x, double y) {
  const double fx = x / r.tile, fy = y / r.tile;
  const long long ix = static_cast<long long>(std::floor(fx));
  const long long iy = static_cast<long long>(std::floor(fy));
  const float variation =
      static_cast<float>(0.9 + 0.2 * HashUnit(Hash(r.seed, kSaltTiles, static_cast<uint64_t>(ix),
                                                   static_cast<uint64_t>(iy))));
  cv::Vec3f color = (((ix + iy) & 1) != 0 ? r.tile_a : r.tile_b) * variation;
  if (GridDistance(x, r.tile) < r.grout_half || GridDistance(y, r.tile) < r.grout_half) {
    color = r.grout;
  }
  // The rug under the capture volume: a border band around stripes.
  const Eigen::Vector2d d(x - r.rug_center.x(), y - r.rug_center.y());
  const double u = r.rug_cos * d.x() + r.rug_sin * d.y();
  const double v = -r.rug_sin * d.x() + r.rug_cos * d.y();
  if (std::abs(u) < r.rug_half_u && std::abs(v) < r.rug_half_v) {
    const double border = std::min(r.rug_half_u - std::abs(u), r.rug_half_v - std::abs(v));
    if (border < 90) {
      color = r.rug_b;
    } else {
      const bool band = (static_cast<long long>(std::floor(u / 160)) & 1) != 0;
      color = band ? r.rug_a : r.rug_a * 0.8f;
    }
  }
  for (const FloorStripe& s : r.stripes) {
    if (SegmentDistance({x, y}, s.a, s.b) < s.half_width) color = s.color;
  }
  return color;
}

cv::Vec3f WallColor(const Room& r, int wall, double u, double z) {
  cv::Vec3f color = r.wall[wall] * static_cast<float>(0.93 + 0.07 * z / r.ceiling);
  if (z < 110) color = r.skirting;
  if (z > 1000 && z < 1040) color = r.rail;
  for (const WallDecor& d : r.decor) {
    if (d.wall != wall || u < d.u0 || u > d.u1 || z < d.z0 || z > d.z1) continue;
    const double edge = std::min({u - d.u0, d.u1 - u, z - d.z0, d.z1 - z});
    switch (d.kind) {
      case WallDecor::kPoster:
        if (edge < 30) {
          color = d.color * 0.35f;
        } else {
          const bool stripe = (static_cast<long long>(std::floor((z - d.z0) / d.period)) & 1) != 0;
          color = stripe ? d.color2 : d.color;
        }
        break;
      case WallDecor::kWindow: {
        const double mid_u = 0.5 * (d.u0 + d.u1), mid_z = 0.5 * (d.z0 + d.z1);
        const bool frame = edge < 60 || std::abs(u - mid_u) < 30 || std::abs(z - mid_z) < 30;
        color = frame ? Rgb(235, 235, 230)
                      : Mixed(Rgb(175, 205, 235), Rgb(240, 245, 250), (z - d.z0) / (d.z1 - d.z0));
        break;
      }
      case WallDecor::kDoor: {
        const bool frame = edge < 50;
        const bool handle = std::abs(u - (d.u1 - 110)) < 25 && std::abs(z - 1000) < 25;
        color = frame ? d.color * 0.6f : handle ? Rgb(200, 200, 190) : d.color;
        break;
      }
      case WallDecor::kBlob: {
        // A soft ellipse (a plant, a stain): the interior blends smoothly into the wall.
        const double du = (u - 0.5 * (d.u0 + d.u1)) / (0.5 * (d.u1 - d.u0));
        const double dz = (z - 0.5 * (d.z0 + d.z1)) / (0.5 * (d.z1 - d.z0));
        const double alpha = std::clamp(3.0 * (1.0 - (du * du + dz * dz)), 0.0, 1.0);
        color = Mixed(color, d.color, alpha);
        break;
      }
      case WallDecor::kBoard: {
        // A whiteboard with a frame and a few scribbled lines.
        if (edge < 35) {
          color = Rgb(150, 150, 155);
        } else {
          color = Rgb(238, 238, 235);
          const double spacing = d.period + 80;
          const uint64_t line = static_cast<uint64_t>(std::floor((z - d.z0) / spacing + 0.5));
          const double length = (d.u1 - d.u0) * (0.3 + 0.6 * HashUnit(line));
          if (GridDistance(z - d.z0, spacing) < 6 && u < d.u0 + 60 + length) {
            color = d.color2 * 0.6f;
          }
        }
        break;
      }
    }
  }
  return color;
}

cv::Vec3f CeilingColor(const Room& r, double x, double y) {
  // Ceiling tiles with a grid, and lamps.
  if (GridDistance(x, 600) < 10 || GridDistance(y, 600) < 10) return r.ceiling_color * 0.8f;
  const bool lamp = GridDistance(x - 1200, 2400) < 600 && GridDistance(y, 2400) < 150;
  return lamp ? r.lamp : r.ceiling_color;
}

cv::Vec3f FurnitureColor(const Furniture& f, const Eigen::Vector3d& p, int axis) {
  // Face coordinates: s across the face, w up it (along y for the top face).
  const double s = axis == 0 ? p.y() : p.x();
  const double w = axis == 2 ? p.y() : p.z();
  const double s_lo = axis == 0 ? f.lo.y() : f.lo.x(), s_hi = axis == 0 ? f.hi.y() : f.hi.x();
  const double w_lo = axis == 2 ? f.lo.y() : f.lo.z(), w_hi = axis == 2 ? f.hi.y() : f.hi.z();
  const double edge = std::min({s - s_lo, s_hi - s, w - w_lo, w_hi - w});
  if (f.camera >= 0) return f.color;
  // A darker outline on every face gives the furniture the strong edges of real clutter.
  if (edge < 18) return f.color * 0.5f;
  switch (f.kind) {
    case Furniture::kShelf: {
      if (axis == 2) return f.color;
      if (GridDistance(w - w_lo, 350) < 15) return f.color * 0.45f;
      // Books: vertical strips of random colour and height per shelf.
      const long long shelf = static_cast<long long>(std::floor((w - w_lo) / 350));
      const long long book = static_cast<long long>(std::floor((s - s_lo) / 45));
      const uint64_t h = Hash(static_cast<uint64_t>(shelf), static_cast<uint64_t>(book),
                              static_cast<uint64_t>(f.lo.x() * 7 + f.lo.y()));
      const double top = 120 + 200 * HashUnit(h);
      if (std::fmod(w - w_lo, 350) > top) return f.color * 0.3f;
      return Hsv(HashUnit(h + 1), 0.3 + 0.5 * HashUnit(h + 2), 0.3 + 0.6 * HashUnit(h + 3));
    }
    case Furniture::kStriped: {
      const bool stripe = (static_cast<long long>(std::floor(w / 120)) & 1) != 0;
      return stripe ? f.color2 : f.color;
    }
    default:
      return f.color;
  }
}

// The background as one camera sees it, noise-free: colour, camera depth of the surface, and
// where the floor is (only the floor receives the body's shadow).
struct BackgroundLayer {
  cv::Mat color;  // CV_32FC3 BGR
  cv::Mat depth;  // CV_32F, camera z in mm
  cv::Mat floor;  // CV_8U, 1 on the floor
};

// Ray-casts every pixel. The cameras are distortion-free (SynthCameras), so a pixel's ray is
// R^T ((u - cc) / fc, 1); with that (unnormalised) direction the ray parameter is the depth.
BackgroundLayer RenderBackground(const Room& room, const Lighting& lighting, const Camera& cam,
                                 int camera_index) {
  BackgroundLayer out;
  out.color.create(cam.height, cam.width, CV_32FC3);
  out.depth.create(cam.height, cam.width, CV_32F);
  out.floor = cv::Mat::zeros(cam.height, cam.width, CV_8U);
  const Eigen::Vector3d o = cam.Center();
  const Eigen::Matrix3d rt = cam.R.transpose();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (int v = 0; v < cam.height; ++v) {
    cv::Vec3f* color_row = out.color.ptr<cv::Vec3f>(v);
    float* depth_row = out.depth.ptr<float>(v);
    uint8_t* floor_row = out.floor.ptr<uint8_t>(v);
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d d =
          rt * Eigen::Vector3d((u - cam.cc.x()) / cam.fc.x(), (v - cam.cc.y()) / cam.fc.y(), 1.0);
      // The room's planes from the inside: the nearest one ahead.
      double t = kInf;
      int surface = -1;  // 0..3 walls, 4 floor, 5 ceiling
      auto plane = [&](double t_plane, int which) {
        if (t_plane > 0 && t_plane < t) t = t_plane, surface = which;
      };
      if (d.x() < 0) plane((room.x0 - o.x()) / d.x(), 0);
      if (d.x() > 0) plane((room.x1 - o.x()) / d.x(), 1);
      if (d.y() < 0) plane((room.y0 - o.y()) / d.y(), 2);
      if (d.y() > 0) plane((room.y1 - o.y()) / d.y(), 3);
      if (d.z() < 0) plane(-o.z() / d.z(), 4);
      if (d.z() > 0) plane((room.ceiling - o.z()) / d.z(), 5);
      // Furniture: slab test; the entry face's axis gives the normal.
      const Furniture* hit = nullptr;
      int hit_axis = 0;
      for (const Furniture& f : room.furniture) {
        if (f.camera == camera_index) continue;
        double t_in = -kInf, t_out = kInf;
        int axis_in = 0;
        for (int k = 0; k < 3; ++k) {
          if (d[k] == 0) {
            if (o[k] < f.lo[k] || o[k] > f.hi[k]) t_out = -kInf;
            continue;
          }
          double ta = (f.lo[k] - o[k]) / d[k], tb = (f.hi[k] - o[k]) / d[k];
          if (ta > tb) std::swap(ta, tb);
          if (ta > t_in) t_in = ta, axis_in = k;
          t_out = std::min(t_out, tb);
        }
        if (t_in <= t_out && t_in > 0 && t_in < t) {
          t = t_in;
          hit = &f;
          hit_axis = axis_in;
        }
      }
      const Eigen::Vector3d p = o + t * d;
      cv::Vec3f c;
      Eigen::Vector3d normal;
      if (hit != nullptr) {
        c = FurnitureColor(*hit, p, hit_axis);
        normal = Eigen::Vector3d::Zero();
        normal[hit_axis] = d[hit_axis] > 0 ? -1 : 1;
      } else if (surface == 4) {
        c = FloorColor(room, p.x(), p.y());
        normal = Eigen::Vector3d::UnitZ();
        floor_row[u] = 1;
      } else if (surface == 5) {
        c = CeilingColor(room, p.x(), p.y());
        normal = -Eigen::Vector3d::UnitZ();
      } else if (surface >= 0) {
        c = WallColor(room, surface, surface < 2 ? p.y() : p.x(), p.z());
        normal = Eigen::Vector3d::Zero();
        normal[surface < 2 ? 0 : 1] = (surface % 2 == 0) ? 1 : -1;
      } else {
        c = Rgb(0, 0, 0);  // cannot happen inside a closed room
        normal = Eigen::Vector3d::UnitZ();
        t = kInf;
      }
      // The ceiling is lit by the room, not by the (downward) light.
      const float shade = surface == 5 && hit == nullptr ? 1.0f : lighting.Lambert(normal);
      color_row[u] = c * shade;
      depth_row[u] = static_cast<float>(t);
    }
  }
  return out;
}

// ---- The body ----------------------------------------------------------------------------------

enum class Material { kTorso, kSleeve, kSkin, kHead, kUpperLeg, kLowerLeg, kShoe };

// How the body looks: per-vertex link-local coordinates (the texture space, so the cloth
// pattern moves with the limb), per-link material and axial extent, and the clothing colours.
struct BodyLook {
  std::vector<Eigen::Vector3f> local;
  std::vector<Material> material;  // per link
  std::vector<float> z_lo, z_hi;   // per link, extent of the local z coordinate
  cv::Vec3f shirt, stripe, trousers, belt, skin, hair, shoe;
  bool texture = true;
};

// `rest` carries link labels in vertex_link; `frames` are the links' frames in the rest pose
// (texture coordinates are link-local: cloth patterns move with the limb).
BodyLook MakeBodyLook(const Mesh& rest, const std::vector<std::string>& link_names,
                      const std::vector<Eigen::Isometry3d>& frames, const SynthOptions& o) {
  BodyLook look;
  look.texture = o.texture;
  const int links = static_cast<int>(link_names.size());
  look.z_lo.assign(links, std::numeric_limits<float>::infinity());
  look.z_hi.assign(links, -std::numeric_limits<float>::infinity());
  look.local.resize(rest.vertices.size());
  for (size_t v = 0; v < rest.vertices.size(); ++v) {
    const int link = rest.vertex_link[v];
    if (link < 0 || link >= links) {
      throw std::invalid_argument("synth: rest mesh vertex " + std::to_string(v) +
                                  " has an invalid link " + std::to_string(link));
    }
    look.local[v] = (frames[link].inverse() * rest.vertices[v].cast<double>()).cast<float>();
    look.z_lo[link] = std::min(look.z_lo[link], look.local[v].z());
    look.z_hi[link] = std::max(look.z_hi[link], look.local[v].z());
  }
  for (int link = 0; link < links; ++link) {
    const std::string& name = link_names[link];
    auto ends_with = [&name](const std::string& suffix) {
      return name.size() >= suffix.size() &&
             name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
    };
    Material m = Material::kTorso;
    if (name == "head")
      m = Material::kHead;
    else if (ends_with("upper_arm"))
      m = Material::kSleeve;
    else if (ends_with("lower_arm"))
      m = Material::kSkin;
    else if (ends_with("upper_leg"))
      m = Material::kUpperLeg;
    else if (ends_with("lower_leg"))
      m = Material::kLowerLeg;
    else if (ends_with("foot"))
      m = Material::kShoe;
    look.material.push_back(m);
  }
  // Clothing from small palettes chosen to stand out from each other and from most rooms.
  Random rng(Hash(static_cast<uint64_t>(o.seed), kSaltClothes));
  const cv::Vec3f shirts[] = {Rgb(200, 45, 40),  Rgb(45, 85, 200),  Rgb(40, 150, 75),
                              Rgb(235, 135, 35), Rgb(135, 60, 175), Rgb(30, 150, 165)};
  const cv::Vec3f trousers[] = {Rgb(45, 60, 105), Rgb(55, 55, 62), Rgb(150, 130, 90),
                                Rgb(95, 95, 100)};
  const cv::Vec3f skins[] = {Rgb(225, 180, 150), Rgb(195, 145, 115), Rgb(150, 105, 80),
                             Rgb(240, 200, 172)};
  const cv::Vec3f hairs[] = {Rgb(45, 32, 22), Rgb(95, 62, 32), Rgb(25, 25, 25), Rgb(175, 145, 85)};
  look.shirt = shirts[rng.Int(0, 5)];
  look.stripe = Mixed(look.shirt, Rgb(240, 240, 235), 0.55);
  look.trousers = trousers[rng.Int(0, 3)];
  look.belt = Rgb(70, 45, 30);
  look.skin = skins[rng.Int(0, 3)];
  look.hair = hairs[rng.Int(0, 3)];
  look.shoe = Rgb(28, 28, 30);
  return look;
}

bool Odd(double v) { return (static_cast<long long>(std::floor(v)) & 1) != 0; }

// Cloth albedo at a point given in its link's frame (z along the link's axis for the limbs).
cv::Vec3f Albedo(const BodyLook& look, int link, const Eigen::Vector3f& p) {
  const float lo = look.z_lo[link], hi = look.z_hi[link];
  const float len = std::max(1.0f, hi - lo);
  const float z = p.z() - lo;  // from the link's lower end
  // A fine weave for every fabric, and a pattern per garment.
  const float weave =
      look.texture ? 1.0f + 0.05f * std::sin(0.9f * p.x()) * std::sin(0.9f * p.z() + p.y()) : 1.0f;
  auto shirt = [&]() {
    if (!look.texture) return look.shirt;
    return (Odd(p.z() / 28.0) && Odd(p.z() / 56.0) ? look.stripe : look.shirt) * weave;
  };
  auto trousers = [&]() {
    if (!look.texture) return look.trousers;
    // A woven check.
    const bool check = (Odd(p.x() / 22.0) != Odd(p.y() / 22.0)) != Odd(p.z() / 22.0);
    return look.trousers * ((check ? 1.0f : 0.84f) * weave);
  };
  switch (look.material[link]) {
    case Material::kTorso:
      if (z < 0.17f * len) return trousers();
      if (z < 0.22f * len) return look.belt;
      return shirt();
    case Material::kSleeve:
      // Short sleeves: the upper arm hangs towards -z, so its lower (elbow) part is bare.
      return z < 0.4f * len ? look.skin : shirt();
    case Material::kSkin:
      return look.skin;
    case Material::kHead: {
      // The head faces +y: hair on top and at the back, eyes on the front.
      if (z > 0.72f * len || (p.y() < -10.0f && z > 0.35f * len)) return look.hair;
      const bool eye = p.y() > 0 && std::abs(std::abs(p.x()) - 28.0f) < 11.0f &&
                       std::abs(z - 0.55f * len) < 9.0f;
      return eye ? look.hair * 0.5f : look.skin;
    }
    case Material::kUpperLeg:
      return trousers();
    case Material::kLowerLeg:
      // The lower leg hangs towards -z: its lowest 70 mm (at the ankle) are the shoe.
      return z < 70.0f ? look.shoe : trousers();
    case Material::kShoe:
      return look.shoe;
  }
  return look.shirt;
}

// Smooth vertex normals (area-weighted face normals), world frame.
void VertexNormals(const Mesh& mesh, std::vector<Eigen::Vector3f>* normals) {
  normals->assign(mesh.vertices.size(), Eigen::Vector3f::Zero());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3f n = (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                                  .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (int k = 0; k < 3; ++k) (*normals)[t[k]] += n;
  }
  for (Eigen::Vector3f& n : *normals) {
    const float norm = n.norm();
    n = norm > 0 ? Eigen::Vector3f(n / norm) : Eigen::Vector3f::UnitZ();
  }
}

struct ProjectedVertex {
  double u = 0, v = 0, inv_z = 0;
  bool valid = false;
};

void ProjectVertices(const std::vector<Eigen::Vector3f>& points, const Camera& cam,
                     std::vector<ProjectedVertex>* out) {
  out->resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d x = points[i].cast<double>();
    ProjectedVertex& p = (*out)[i];
    Eigen::Vector2d uv;
    p.valid = cam.Project(x, &uv);
    if (!p.valid) continue;
    p.u = uv.x();
    p.v = uv.y();
    p.inv_z = 1.0 / (cam.R.row(2).dot(x) + cam.T.z());
  }
}

// Calls pixel(x, y, w0, w1, w2) for every pixel centre inside the triangle (pixel (0, 0) is the
// centre of the top-left pixel) with its barycentric coordinates, and grows `box` by the
// triangle's clipped bounding box.
template <typename PixelFn>
void ScanTriangle(const ProjectedVertex& a, const ProjectedVertex& b, const ProjectedVertex& c,
                  int width, int height, cv::Rect* box, PixelFn&& pixel) {
  const double area = (b.u - a.u) * (c.v - a.v) - (c.u - a.u) * (b.v - a.v);
  if (!(std::abs(area) > 1e-12)) return;
  // Clamp in floating point first: vertices just in front of the camera project far away.
  const double x_lo = std::max(0.0, std::ceil(std::min({a.u, b.u, c.u})));
  const double x_hi = std::min(width - 1.0, std::floor(std::max({a.u, b.u, c.u})));
  const double y_lo = std::max(0.0, std::ceil(std::min({a.v, b.v, c.v})));
  const double y_hi = std::min(height - 1.0, std::floor(std::max({a.v, b.v, c.v})));
  if (x_lo > x_hi || y_lo > y_hi) return;
  const double inv_area = 1.0 / area;
  for (int y = static_cast<int>(y_lo); y <= static_cast<int>(y_hi); ++y) {
    for (int x = static_cast<int>(x_lo); x <= static_cast<int>(x_hi); ++x) {
      const double w1 = ((x - a.u) * (c.v - a.v) - (c.u - a.u) * (y - a.v)) * inv_area;
      const double w2 = ((b.u - a.u) * (y - a.v) - (x - a.u) * (b.v - a.v)) * inv_area;
      const double w0 = 1.0 - w1 - w2;
      if (w0 < 0 || w1 < 0 || w2 < 0) continue;
      pixel(x, y, w0, w1, w2);
    }
  }
  *box |= cv::Rect(static_cast<int>(x_lo), static_cast<int>(y_lo),
                   static_cast<int>(x_hi - x_lo) + 1, static_cast<int>(y_hi - y_lo) + 1);
}

// Everything the frames share: cameras, their backgrounds, the body's look.
struct Scene {
  explicit Scene(const SynthOptions& options) : lighting(options.light) {}
  Lighting lighting;
  std::vector<Camera> cameras;
  std::vector<BackgroundLayer> backgrounds;
  cv::Mat vignette;  // CV_32FC3, multiplies the linear image
  BodyLook look;
};

// Darkens the floor where the body's shadow falls: body vertices cast along the light onto
// z = 0, the triangles filled, the mask blurred into a soft shadow.
void ApplyShadow(const Scene& scene, int camera, const Mesh& posed,
                 const std::vector<Eigen::Vector3f>& shadow_points, cv::Mat* image) {
  const Camera& cam = scene.cameras[camera];
  std::vector<ProjectedVertex> pv;
  ProjectVertices(shadow_points, cam, &pv);
  cv::Mat mask = cv::Mat::zeros(cam.height, cam.width, CV_32F);
  cv::Rect box;
  for (const Eigen::Vector3i& t : posed.triangles) {
    const ProjectedVertex &a = pv[t[0]], &b = pv[t[1]], &c = pv[t[2]];
    if (!a.valid || !b.valid || !c.valid) continue;
    ScanTriangle(a, b, c, cam.width, cam.height, &box,
                 [&mask](int x, int y, double, double, double) { mask.at<float>(y, x) = 1.0f; });
  }
  if (box.area() == 0) return;
  // The penumbra: ~50 mm at ~4 m, in pixels of this camera.
  const double sigma = std::max(0.8, 50.0 * cam.fc.x() / 4000.0 / 2.0);
  const int margin = static_cast<int>(std::ceil(3 * sigma)) + 1;
  const cv::Rect roi =
      cv::Rect(box.x - margin, box.y - margin, box.width + 2 * margin, box.height + 2 * margin) &
      cv::Rect(0, 0, cam.width, cam.height);
  cv::Mat soft;
  cv::GaussianBlur(mask(roi), soft, cv::Size(0, 0), sigma, sigma, cv::BORDER_CONSTANT);
  const cv::Mat& floor = scene.backgrounds[camera].floor;
  const float darkening = scene.lighting.shadow;
  for (int y = 0; y < roi.height; ++y) {
    const float* s = soft.ptr<float>(y);
    const uint8_t* f = floor.ptr<uint8_t>(roi.y + y) + roi.x;
    cv::Vec3f* px = image->ptr<cv::Vec3f>(roi.y + y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      if (f[x] != 0 && s[x] > 0) px[x] *= 1.0f - darkening * std::min(1.0f, s[x]);
    }
  }
}

// Z-buffered, shaded, textured body over the background (only where it is nearer than the
// background surface).
void DrawBody(const Scene& scene, int camera, const Mesh& posed,
              const std::vector<Eigen::Vector3f>& normals, cv::Mat* image) {
  const Camera& cam = scene.cameras[camera];
  const cv::Mat& limit = scene.backgrounds[camera].depth;
  std::vector<ProjectedVertex> pv;
  ProjectVertices(posed.vertices, cam, &pv);
  cv::Mat depth(cam.height, cam.width, CV_32F, cv::Scalar(std::numeric_limits<float>::infinity()));
  cv::Mat face(cam.height, cam.width, CV_32S, cv::Scalar(-1));
  cv::Mat bary(cam.height, cam.width, CV_32FC2);
  cv::Rect box;
  for (int f = 0; f < static_cast<int>(posed.triangles.size()); ++f) {
    const Eigen::Vector3i& t = posed.triangles[f];
    const ProjectedVertex &a = pv[t[0]], &b = pv[t[1]], &c = pv[t[2]];
    if (!a.valid || !b.valid || !c.valid) continue;
    ScanTriangle(a, b, c, cam.width, cam.height, &box,
                 [&](int x, int y, double w0, double w1, double w2) {
                   // Perspective-correct: interpolate 1/z and attribute/z linearly.
                   const double inv_z = w0 * a.inv_z + w1 * b.inv_z + w2 * c.inv_z;
                   const float z = static_cast<float>(1.0 / inv_z);
                   if (z >= depth.at<float>(y, x) || z >= limit.at<float>(y, x)) return;
                   depth.at<float>(y, x) = z;
                   face.at<int>(y, x) = f;
                   bary.at<cv::Vec2f>(y, x) = cv::Vec2f(static_cast<float>(w1 * b.inv_z / inv_z),
                                                        static_cast<float>(w2 * c.inv_z / inv_z));
                 });
  }
  const Eigen::Vector3f light = scene.lighting.direction.cast<float>();
  const float ambient = scene.lighting.ambient, diffuse = scene.lighting.diffuse;
  const BodyLook& look = scene.look;
  for (int y = box.y; y < box.y + box.height; ++y) {
    const int* face_row = face.ptr<int>(y);
    const cv::Vec2f* bary_row = bary.ptr<cv::Vec2f>(y);
    cv::Vec3f* out = image->ptr<cv::Vec3f>(y);
    for (int x = box.x; x < box.x + box.width; ++x) {
      const int f = face_row[x];
      if (f < 0) continue;
      const Eigen::Vector3i& t = posed.triangles[f];
      const float b1 = bary_row[x][0], b2 = bary_row[x][1], b0 = 1.0f - b1 - b2;
      // The triangle's link: that of its nearest vertex (meshes may straddle links).
      const int nearest = b0 >= b1 && b0 >= b2 ? t[0] : b1 >= b2 ? t[1] : t[2];
      const int link = posed.vertex_link[nearest];
      const Eigen::Vector3f local =
          b0 * look.local[t[0]] + b1 * look.local[t[1]] + b2 * look.local[t[2]];
      Eigen::Vector3f n = b0 * normals[t[0]] + b1 * normals[t[1]] + b2 * normals[t[2]];
      const float norm = n.norm();
      if (norm > 0) n /= norm;
      const float shade = ambient + diffuse * std::max(0.0f, n.dot(light));
      out[x] = Albedo(look, link, local) * shade;
    }
  }
}

// Optics and sensor: a slight blur (no real lens is pixel-sharp), vignetting, Gaussian noise,
// 8-bit rounding.
cv::Mat FinishImage(const cv::Mat& linear, const cv::Mat& vignette, double sigma,
                    uint64_t noise_seed) {
  cv::Mat image;
  cv::GaussianBlur(linear, image, cv::Size(3, 3), 0.7, 0.7, cv::BORDER_REPLICATE);
  cv::multiply(image, vignette, image);
  if (sigma > 0) {
    cv::Mat noise(image.size(), CV_32FC3);
    cv::RNG rng(noise_seed);
    rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(sigma));
    image += noise;
  }
  cv::Mat out;
  image.convertTo(out, CV_8UC3);  // rounds and saturates
  return out;
}

cv::Mat MakeVignette(int width, int height) {
  cv::Mat v(height, width, CV_32FC3);
  const double cx = (width - 1) / 2.0, cy = (height - 1) / 2.0;
  const double r2_max = cx * cx + cy * cy;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / r2_max;
      const float f = static_cast<float>(1.0 - 0.18 * r2);
      v.at<cv::Vec3f>(y, x) = cv::Vec3f(f, f, f);
    }
  }
  return v;
}

void CheckOptions(const SynthOptions& o) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("synth: " + what); };
  if (o.frames < 1) fail("frames must be >= 1");
  if (o.cameras < 1) fail("cameras must be >= 1");
  if (o.width < 16 || o.height < 16) fail("width and height must be >= 16");
  if (!(o.fps > 0) || !std::isfinite(o.fps)) fail("fps must be positive");
  if (!(o.noise_sigma >= 0)) fail("noise_sigma must be >= 0");
  if (!(o.camera_distance_mm >= 2500)) fail("camera_distance_mm must be >= 2500");
  if (!(o.camera_height_mm > 0)) fail("camera_height_mm must be positive");
  if (!(o.focal_px >= 0)) fail("focal_px must be >= 0");
  if (std::find(MotionNames().begin(), MotionNames().end(), o.motion) == MotionNames().end()) {
    fail("unknown motion '" + o.motion + "' (expected walk, gestures or boxing)");
  }
}

}  // namespace

// ---- Public interface
// ----------------------------------------------------------------------------

void ReadSynthOptions(ConfigReader* r, SynthOptions* o) {
  o->frames = r->Int("frames", o->frames, 1, 1000000);
  o->cameras = r->Int("cameras", o->cameras, 1, 64);
  o->width = r->Int("width", o->width, 16, 8192);
  o->height = r->Int("height", o->height, 16, 8192);
  o->fps = r->Double("fps", o->fps, 1, 10000);
  o->seed = r->Int("seed", o->seed, 0, std::numeric_limits<int>::max());
  o->noise_sigma = r->Double("noise_sigma", o->noise_sigma, 0, 128);
  o->motion = r->Choice("motion", o->motion, MotionNames());
  // The walk circle (1400 mm) plus the body must stay well inside the camera ring.
  o->camera_distance_mm = r->Double("camera_distance_mm", o->camera_distance_mm, 2500, 50000);
  o->camera_height_mm = r->Double("camera_height_mm", o->camera_height_mm, 100, 20000);
  o->focal_px = r->Double("focal_px", o->focal_px, 0, 1e6);
  o->texture = r->Bool("texture", o->texture);
  o->shadows = r->Bool("shadows", o->shadows);
  const ConfigNode light = r->Child("light");
  if (!light.json().is_null()) {
    ConfigReader l(light);
    const SynthOptions::Light& d = o->light;
    const std::vector<double> dir =
        l.Doubles("direction", {d.direction.x(), d.direction.y(), d.direction.z()});
    if (dir.size() != 3) throw ConfigError(light.ChildPointer("direction"), "must be 3 numbers [x, y, z]");
    const Eigen::Vector3d v(dir[0], dir[1], dir[2]);
    // The shadow is cast along the light onto the floor: the light must come from above.
    if (!(v.norm() > 0) || v.z() < 0.1 * v.norm()) {
      throw ConfigError(light.ChildPointer("direction"), "must point upwards (z > 0.1 |direction|), towards the light");
    }
    o->light.direction = v;
    o->light.ambient = l.Double("ambient", d.ambient, 0, 2);
    o->light.diffuse = l.Double("diffuse", d.diffuse, 0, 2);
    o->light.shadow = l.Double("shadow", d.shadow, 0, 1);
    l.Finish();
  }
  const ConfigNode model = r->Child("model");
  if (!model.json().is_null()) {
    if (!model.json().is_object()) {
      model.Fail("must be an object {\"type\": ..., \"options\": {...}}, got " +
                 model.json().dump());
    }
    const auto type = model.json().find("type");
    if (type == model.json().end() || !type->is_string()) {
      throw ConfigError(model.ChildPointer("type"), "must be a string naming a body model");
    }
    o->model_config = model.json();
  }
  const ConfigNode mocap = r->Child("mocap");
  if (!mocap.json().is_null()) {
    ConfigReader m(mocap);
    if (m.String("file", "").empty()) throw ConfigError(mocap.ChildPointer("file"), "missing key (a BVH file)");
    m.Double("unit_mm", 1.0, 1e-6, 1e6);
    m.Int("first_frame", 0, 0, 100000000);
    m.Bool("ankles", true);
    m.Choice("head_top", "mesh", {"mesh", "clip"});
    for (const char* map : {"joint_map", "endpoint_map"}) {
      const ConfigNode n = m.Child(map);
      if (n.json().is_null()) continue;
      if (!n.json().is_object()) n.Fail("must be an object of names");
      for (auto it = n.json().begin(); it != n.json().end(); ++it) {
        if (!it->is_string()) throw ConfigError(n.ChildPointer(it.key()), "must be a joint name");
      }
    }
    m.Finish();
    o->mocap = mocap.json();
  }
  const ConfigNode mesh = r->Child("mesh");
  if (!mesh.json().is_null()) {
    ConfigReader m(mesh);
    m.String("file", "");
    m.Double("unit_mm", 1000.0, 1e-6, 1e6);
    m.Finish();
    o->mesh = mesh.json();
  }
}

nlohmann::json SynthOptionsToJson(const SynthOptions& o) {
  return {{"frames", o.frames},
          {"cameras", o.cameras},
          {"width", o.width},
          {"height", o.height},
          {"fps", o.fps},
          {"seed", o.seed},
          {"noise_sigma", o.noise_sigma},
          {"motion", o.motion},
          {"camera_distance_mm", o.camera_distance_mm},
          {"camera_height_mm", o.camera_height_mm},
          {"focal_px", o.focal_px},
          {"texture", o.texture},
          {"shadows", o.shadows},
          {"light",
           {{"direction", {o.light.direction.x(), o.light.direction.y(), o.light.direction.z()}},
            {"ambient", o.light.ambient},
            {"diffuse", o.light.diffuse},
            {"shadow", o.light.shadow}}},
          {"model", o.model_config},
          {"mocap", o.mocap},
          {"mesh", o.mesh}};
}

std::vector<Camera> SynthCameras(const SynthOptions& o) {
  if (o.cameras < 1) throw std::invalid_argument("synth: cameras must be >= 1");
  const double focal = o.focal_px > 0 ? o.focal_px : 620.0 * o.width / 656.0;
  const Eigen::Vector3d target(0, 0, 1000);
  std::vector<Camera> cameras;
  for (int i = 0; i < o.cameras; ++i) {
    const double azimuth = (30.0 + 360.0 * i / o.cameras) * kPi / 180.0;
    const Eigen::Vector3d eye(o.camera_distance_mm * std::cos(azimuth),
                              o.camera_distance_mm * std::sin(azimuth), o.camera_height_mm);
    cameras.push_back(MakeLookAtCamera("C" + std::to_string(i + 1), eye, target,
                                       Eigen::Vector3d::UnitZ(), o.width, o.height, focal));
  }
  return cameras;
}

State SynthMotionState(const SkeletonBodyModel& model, const std::string& motion,
                       double t_seconds) {
  return MotionState(model, FindSkeletonLinks(model), motion, t_seconds);
}

namespace {

// Renders every frame of a performance (the posed body per frame) over the scene and writes the
// sequence with its ground truth.
void RenderSequence(Scene& scene, const SynthOptions& options, const std::string& out_dir,
                    const std::function<void(int done, int total)>& progress,
                    const std::function<void(int frame, Mesh* posed)>& pose,
                    std::vector<Endpoints> endpoints, std::vector<State> states,
                    const std::string& name, const nlohmann::json& extra) {
  SequenceHeader header;
  header.name = name;
  header.fps = options.fps;
  header.frame_count = options.frames;
  for (const Camera& c : scene.cameras) header.camera_names.push_back(c.name);
  header.width = options.width;
  header.height = options.height;
  header.model = options.model_config;
  header.image_format = "png";
  header.extra = extra;
  SequenceWriter writer(out_dir, header, scene.cameras);

  const Room room = MakeRoom(options, scene.cameras);
  const int num_cameras = static_cast<int>(scene.cameras.size());
  scene.backgrounds.resize(num_cameras);
  std::vector<cv::Mat> background_images(num_cameras);
  tbb::parallel_for(0, num_cameras, [&](int c) {
    scene.backgrounds[c] = RenderBackground(room, scene.lighting, scene.cameras[c], c);
    // The empty scene gets its own noise, as a real background shot would.
    background_images[c] = FinishImage(
        scene.backgrounds[c].color, scene.vignette, options.noise_sigma,
        Hash(static_cast<uint64_t>(options.seed), kSaltBackgroundNoise, static_cast<uint64_t>(c)));
  });
  for (int c = 0; c < num_cameras; ++c) writer.WriteBackground(c, background_images[c]);

  std::mutex progress_mutex;
  int done = 0;
  const Eigen::Vector3f light = scene.lighting.direction.cast<float>();
  tbb::parallel_for(
      tbb::blocked_range<int>(0, options.frames, 1), [&](const tbb::blocked_range<int>& range) {
        Mesh posed;
        std::vector<Eigen::Vector3f> normals, shadow_points;
        for (int f = range.begin(); f != range.end(); ++f) {
          pose(f, &posed);
          VertexNormals(posed, &normals);
          shadow_points.resize(posed.vertices.size());
          for (size_t v = 0; v < posed.vertices.size(); ++v) {
            const Eigen::Vector3f& p = posed.vertices[v];
            // Along the light onto the floor; points below it (none should be) stay put.
            shadow_points[v] = p - light * (std::max(0.0f, p.z()) / light.z());
          }
          for (int c = 0; c < num_cameras; ++c) {
            cv::Mat image = scene.backgrounds[c].color.clone();
            if (options.shadows) ApplyShadow(scene, c, posed, shadow_points, &image);
            DrawBody(scene, c, posed, normals, &image);
            writer.WriteImage(
                f, c,
                FinishImage(image, scene.vignette, options.noise_sigma,
                            Hash(static_cast<uint64_t>(options.seed), kSaltFrameNoise,
                                 static_cast<uint64_t>(f), static_cast<uint64_t>(c))));
          }
          if (progress) {
            std::lock_guard<std::mutex> lock(progress_mutex);
            progress(++done, options.frames);
          }
        }
      });

  writer.SetGroundTruth(std::move(endpoints), std::move(states));
  writer.Finish();
}


// ---- Real motion capture: a BVH clip drives a skinned mesh -----------------------------------


bool StartsWith(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }
bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// The tracking link a mesh bone belongs to (for clothing and labels): by name, for the CMU /
// MakeHuman rig and for the generated mesh, whose bones are named after the links.
int BoneLink(const std::string& bone, const std::vector<std::string>& link_names) {
  for (size_t l = 0; l < link_names.size(); ++l) {
    if (bone == link_names[l]) return static_cast<int>(l);
  }
  const std::string side = StartsWith(bone, "Left") ? "left_" : StartsWith(bone, "Right") ? "right_" : "";
  std::string link = "torso";
  if (Contains(bone, "Head") || Contains(bone, "Neck")) link = "head";
  else if (!side.empty() && (Contains(bone, "ForeArm") || Contains(bone, "Hand") || Contains(bone, "Finger") ||
                             Contains(bone, "Thumb") || Contains(bone, "Elbow") || Contains(bone, "Wrist")))
    link = side + "lower_arm";
  else if (!side.empty() && (Contains(bone, "Arm") || (Contains(bone, "Shoulder") && !Contains(bone, "Collar"))))
    link = side + "upper_arm";
  else if (!side.empty() && (Contains(bone, "Foot") || Contains(bone, "Toe") || Contains(bone, "Ankle")))
    link = side + "foot";
  else if (!side.empty() && (Contains(bone, "UpLeg") || Contains(bone, "Hip")))
    link = side + "upper_leg";
  else if (!side.empty() && (Contains(bone, "Leg") || Contains(bone, "Knee")))
    link = side + "lower_leg";
  for (size_t l = 0; l < link_names.size(); ++l) {
    if (link == link_names[l]) return static_cast<int>(l);
  }
  if (Contains(link, "foot")) return BoneLink(side + "lower_leg", link_names);  // a model without feet
  return 0;
}

// Mesh bone -> clip joint. The MakeHuman rig uses CMU names; the Boxing_Toes clip has its own.
std::map<std::string, std::string> DefaultJointMap(const SkinnedMesh& mesh, const BvhClip& clip) {
  const bool cmu_clip = clip.JointIndex("LeftUpLeg") >= 0;
  static const std::map<std::string, std::string> kToBoxing = {
      {"Hips", "Hips"}, {"LowerBack", "Ab"}, {"Spine1", "Chest"}, {"Neck", "Neck"}, {"Head", "Head"},
      {"LeftShoulder", "LeftCollar"}, {"LeftArm", "LeftShoulder"}, {"LeftForeArm", "LeftElbow"},
      {"LeftHand", "LeftWrist"}, {"RightShoulder", "RightCollar"}, {"RightArm", "RightShoulder"},
      {"RightForeArm", "RightElbow"}, {"RightHand", "RightWrist"}, {"LeftUpLeg", "LeftHip"},
      {"LeftLeg", "LeftKnee"}, {"LeftFoot", "LeftAnkle"}, {"LeftToeBase", "LeftToes"},
      {"RightUpLeg", "RightHip"}, {"RightLeg", "RightKnee"}, {"RightFoot", "RightAnkle"},
      {"RightToeBase", "RightToes"}};
  // Generated meshes: bones named after the links.
  static const std::map<std::string, std::string> kLinksToCmu = {
      {"torso", "Hips"}, {"head", "Head"}, {"left_upper_arm", "LeftArm"}, {"left_lower_arm", "LeftForeArm"},
      {"right_upper_arm", "RightArm"}, {"right_lower_arm", "RightForeArm"}, {"left_upper_leg", "LeftUpLeg"},
      {"left_lower_leg", "LeftLeg"}, {"right_upper_leg", "RightUpLeg"}, {"right_lower_leg", "RightLeg"},
      {"left_foot", "LeftFoot"}, {"right_foot", "RightFoot"}};
  std::map<std::string, std::string> map;
  for (const SkinBone& b : mesh.bones) {
    std::string joint = b.name;
    if (auto it = kLinksToCmu.find(b.name); it != kLinksToCmu.end()) joint = it->second;
    if (!cmu_clip) {
      auto it = kToBoxing.find(joint);
      joint = it == kToBoxing.end() ? "" : it->second;
    }
    if (joint == "LeftHandFinger1") joint = "LeftHandIndex1";
    if (joint == "RightHandFinger1") joint = "RightHandIndex1";
    if (!joint.empty() && clip.JointIndex(joint) >= 0) map[b.name] = joint;
  }
  return map;
}

// Builds the per-bone skinning transforms of every frame: bone b follows its clip joint j,
//   M_b(t) = T(p_j(t)) * R_j(t) R_j(rest)^-1 * Q_b * T(-head_b),
// where Q_b turns the mesh's rest bone direction (A-pose) onto the clip's rest direction (the
// T-pose of zero channels): the rest-pose correction. Unmapped bones follow their parent.
void SynthesizeMocap(const BodyModel& model, const SynthOptions& options, const std::string& out_dir,
                     const std::function<void(int done, int total)>& progress, Scene& scene,
                     const std::vector<std::string>& link_names) {
  const nlohmann::json& mo = options.mocap;
  const std::string file = mo.at("file").get<std::string>();
  const BvhClip clip = ReadBvh(file);
  BvhFrameConvention conv;
  conv.unit_mm = mo.value("unit_mm", 1.0);
  const int first = mo.value("first_frame", 0);
  std::vector<double> clip_frames;
  try {
    clip_frames = ResampleFrames(clip, first, options.frames, options.fps);
  } catch (const std::exception& e) {
    throw std::runtime_error(file + ": " + e.what());
  }
  if (clip_frames.empty() || clip_frames.back() > static_cast<double>(clip.frames.size() - 1)) {
    throw std::runtime_error(file + ": " + std::to_string(clip.frames.size()) + " frames at " +
                             std::to_string(clip.fps()) + " Hz cannot give " + std::to_string(options.frames) +
                             " frames at " + std::to_string(options.fps) + " Hz from frame " + std::to_string(first));
  }
  // The surface.
  BodyDimensions generic;
  generic.ankles = true;
  const KinematicSkeleton generic_skeleton(generic);
  const std::string mesh_file = options.mesh.is_object() ? options.mesh.value("file", "") : "";
  SkinnedMesh mesh = mesh_file.empty()
                         ? GenerateSkinnedMesh(generic_skeleton)
                         : LoadSkinnedMesh(mesh_file, options.mesh.value("unit_mm", 1000.0));
  std::map<std::string, std::string> joint_map = DefaultJointMap(mesh, clip);
  if (mo.contains("joint_map")) {
    for (auto it = mo["joint_map"].begin(); it != mo["joint_map"].end(); ++it) {
      if (mesh.BoneIndex(it.key()) < 0) throw std::runtime_error("mocap.joint_map: the mesh has no bone " + it.key());
      if (clip.JointIndex(it.value()) < 0) throw std::runtime_error("mocap.joint_map: " + file + " has no joint " + it.value().get<std::string>());
      joint_map[it.key()] = it.value();
    }
  }
  const int nb = static_cast<int>(mesh.bones.size());
  std::vector<int> bone_joint(nb, -1);
  for (int b = 0; b < nb; ++b) {
    if (auto it = joint_map.find(mesh.bones[b].name); it != joint_map.end()) bone_joint[b] = clip.JointIndex(it->second);
  }
  // The clip's rest pose: every channel zero.
  BvhClip rest_clip = clip;
  rest_clip.frames.assign(1, std::vector<double>(clip.frames[0].size(), 0.0));
  const std::vector<Eigen::Isometry3d> rest = BvhGlobalTransforms(rest_clip, 0, conv);
  // A bone's direction partner: the clip joint of its first mapped child bone.
  auto child_joint = [&](int b) {
    for (int c = 0; c < nb; ++c) {
      if (mesh.bones[c].parent == b && bone_joint[c] >= 0 && bone_joint[c] != bone_joint[b]) return bone_joint[c];
    }
    return -1;
  };
  // Uniform scale of the mesh to the clip's subject: median ratio of mapped bone lengths.
  std::vector<double> ratios;
  for (int b = 0; b < nb; ++b) {
    const int j = bone_joint[b], c = child_joint(b);
    if (j < 0 || c < 0) continue;
    const double mesh_len = (mesh.bones[b].tail - mesh.bones[b].head).norm();
    const double clip_len = (rest[c].translation() - rest[j].translation()).norm();
    if (mesh_len > 1 && clip_len > 1) ratios.push_back(clip_len / mesh_len);
  }
  if (ratios.size() < 4) throw std::runtime_error(file + ": fewer than 4 mesh bones map onto clip joints");
  std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
  const float scale = static_cast<float>(ratios[ratios.size() / 2]);
  for (auto& v : mesh.mesh.vertices) v *= scale;
  for (SkinBone& b : mesh.bones) {
    b.head *= scale;
    b.tail *= scale;
  }
  std::vector<Eigen::Quaterniond> correction(nb, Eigen::Quaterniond::Identity());
  for (int b = 0; b < nb; ++b) {
    const int j = bone_joint[b], c = child_joint(b);
    if (j >= 0 && c >= 0) {
      correction[b] = Eigen::Quaterniond::FromTwoVectors(mesh.bones[b].tail - mesh.bones[b].head,
                                                         rest[c].translation() - rest[j].translation());
    } else if (mesh.bones[b].parent >= 0) {
      correction[b] = correction[mesh.bones[b].parent];
    }
  }
  // Ground truth: the clip's own joints, centred on the origin (the cameras look there) with the
  // lowest ankle of the sequence at 70 mm.
  EndpointJointMap endpoint_map = DefaultEndpointMap(clip);
  if (mo.contains("endpoint_map")) {
    for (auto it = mo["endpoint_map"].begin(); it != mo["endpoint_map"].end(); ++it) endpoint_map[it.key()] = it.value();
  }
  const int nf = options.frames;
  std::vector<std::vector<Eigen::Isometry3d>> globals(nf);
  std::vector<Endpoints> endpoints(nf);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double lowest = std::numeric_limits<double>::infinity();
  for (int f = 0; f < nf; ++f) {
    globals[f] = BvhGlobalTransforms(clip, clip_frames[f], conv);
    endpoints[f] = BvhEndpoints(clip, clip_frames[f], conv, endpoint_map);
    centre += endpoints[f].col(kTorsoDistal) / nf;
    lowest = std::min({lowest, endpoints[f](2, kLeftLowerLegDistal), endpoints[f](2, kRightLowerLegDistal)});
  }
  const Eigen::Vector3d shift(-centre.x(), -centre.y(), 70.0 - lowest);
  for (int f = 0; f < nf; ++f) {
    endpoints[f].colwise() += shift;
    for (auto& g : globals[f]) g.pretranslate(shift);
  }
  // Labels and look: each vertex's dominant bone -> its tracking link.
  std::vector<int> bone_link(nb);
  for (int b = 0; b < nb; ++b) bone_link[b] = BoneLink(mesh.bones[b].name, link_names);
  Mesh rest_mesh = mesh.mesh;
  for (int& l : rest_mesh.vertex_link) l = bone_link[l];
  scene.look = MakeBodyLook(rest_mesh, link_names,
                            std::vector<Eigen::Isometry3d>(link_names.size(), Eigen::Isometry3d::Identity()),
                            options);
  scene.vignette = MakeVignette(options.width, options.height);
  auto pose = [&](int f, Mesh* posed) {
    std::vector<Eigen::Isometry3d> m(nb);
    for (int b = 0; b < nb; ++b) {
      const int j = bone_joint[b];
      if (j < 0) {
        m[b] = mesh.bones[b].parent >= 0 ? m[mesh.bones[b].parent] : Eigen::Isometry3d(Eigen::Translation3d(shift));
        continue;
      }
      Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
      t.linear() = globals[f][j].linear() * rest[j].linear().transpose() * correction[b].toRotationMatrix();
      t.translation() = globals[f][j].translation() - t.linear() * mesh.bones[b].head;
      m[b] = t;
    }
    if (posed->triangles.size() != rest_mesh.triangles.size()) *posed = rest_mesh;
    SkinVertices(mesh, m, posed);
  };
  // The top of the head (headDistal) is the rendered head's, by the skinned_mesh model's rule:
  // the head axis runs from the neck to the mean of the head vertices within 15 mm of the top
  // (along the clip's neck -> Head_End direction), the length to the farthest vertex along it.
  // The clip's Head_End is where the BVH conversion ended its head bone, which after the mesh's
  // uniform scaling lies inside the rendered head (with the MakeHuman body 65-70 mm below its
  // top on the CMU clips, 15 mm on Boxing_Toes); HumanEva's headDistal is the top of the
  // subject's head, and the tracker sees the rendered head. "head_top": "clip" keeps Head_End.
  double head_top_offset = 0;
  const auto head_link = std::find(link_names.begin(), link_names.end(), "head") - link_names.begin();
  if (mo.value("head_top", std::string("mesh")) == "mesh" && head_link < static_cast<long>(link_names.size())) {
    Mesh posed;
    std::vector<Eigen::Vector3d> head;
    for (int f = 0; f < nf; ++f) {
      pose(f, &posed);
      const Eigen::Vector3d neck = endpoints[f].col(kHeadProximal), top = endpoints[f].col(kHeadDistal);
      if (!neck.allFinite() || !top.allFinite()) continue;
      head.clear();
      for (size_t v = 0; v < posed.vertices.size(); ++v) {
        if (posed.vertex_link[v] == head_link) head.push_back(posed.vertices[v].cast<double>() - neck);
      }
      if (head.empty()) continue;
      const Eigen::Vector3d up = (top - neck).normalized();
      double highest = -std::numeric_limits<double>::infinity();
      for (const auto& p : head) highest = std::max(highest, p.dot(up));
      Eigen::Vector3d cap = Eigen::Vector3d::Zero();
      int count = 0;
      for (const auto& p : head) {
        if (p.dot(up) >= highest - 15.0) {
          cap += p;
          ++count;
        }
      }
      const Eigen::Vector3d axis = (cap / count).normalized();
      double length = 0;
      for (const auto& p : head) length = std::max(length, p.dot(axis));
      head_top_offset += (length - (top - neck).norm()) / nf;
      endpoints[f].col(kHeadDistal) = neck + length * axis;
    }
  }
  // Ground-truth states: limb lengths fitted once per sequence, then inverse kinematics.
  BodyDimensions base;
  base.ankles = mo.value("ankles", true);
  const BodyDimensions dims = FitDimensions(endpoints, base);
  const KinematicSkeleton subject(dims);
  const std::vector<IkResult> fits = FitSequence(subject, endpoints, subject.DefaultPose());
  std::vector<State> states;
  std::vector<double> rms;
  double worst = 0;
  for (const IkResult& r : fits) {
    states.push_back(r.state);
    rms.push_back(r.rms_mm);
    worst = std::max(worst, r.max_mm);
  }
  double rms_mean = 0;
  for (double v : rms) rms_mean += v / rms.size();
  nlohmann::json extra = SynthOptionsToJson(options);
  extra["subject_dimensions"] = {
      {"torso_length", dims.torso_length}, {"head_length", dims.head_length},
      {"shoulder_half_width", dims.shoulder_half_width}, {"shoulder_height", dims.shoulder_height},
      {"hip_half_width", dims.hip_half_width}, {"hip_drop", dims.hip_drop},
      {"upper_arm_length", dims.upper_arm_length}, {"lower_arm_length", dims.lower_arm_length},
      {"upper_leg_length", dims.upper_leg_length}, {"lower_leg_length", dims.lower_leg_length},
      {"foot_length", dims.foot_length}, {"ankles", dims.ankles}};
  extra["ik"] = {{"rms_mm_mean", rms_mean}, {"max_mm", worst}};
  extra["mesh_scale"] = scale;
  extra["head_top_offset_mm"] = head_top_offset;
  (void)model;
  RenderSequence(scene, options, out_dir, progress, pose, endpoints, states,
                 "mocap_" + std::filesystem::path(file).stem().string(), extra);
}

}  // namespace

void Synthesize(const BodyModel& model, const SynthOptions& options, const std::string& out_dir,
                const std::function<void(int done, int total)>& progress) {
  CheckOptions(options);
  const SkeletonLinks links = FindSkeletonLinks(model);

  Scene scene(options);
  scene.cameras = SynthCameras(options);
  std::vector<std::string> link_names;
  for (const LinkInfo& l : model.links()) link_names.push_back(l.name);
  if (!options.mocap.is_null()) {
    SynthesizeMocap(model, options, out_dir, progress, scene, link_names);
    return;
  }
  scene.look = MakeBodyLook(model.RestMesh(), link_names,
                            model.ForwardKinematics(model.DefaultPose()), options);
  scene.vignette = MakeVignette(options.width, options.height);

  std::vector<State> states(options.frames);
  std::vector<Endpoints> endpoints(options.frames);
  for (int f = 0; f < options.frames; ++f) {
    states[f] = MotionState(model, links, options.motion, f / options.fps);
    endpoints[f] = model.ComputeEndpoints(states[f]);
  }

  RenderSequence(scene, options, out_dir, progress,
                 [&model, &states](int f, Mesh* posed) { model.PoseMesh(states[f], posed); },
                 endpoints, states, "synth_" + options.motion, SynthOptionsToJson(options));
}

void SynthesizeInPlace(const BodyModel& model, const SynthOptions& options, const std::string& out_dir,
                       const std::function<void(int done, int total)>& progress,
                       const std::function<void(const std::string& folder)>& finish,
                       const std::function<bool()>& made_meanwhile) {
  namespace fs = std::filesystem;
  fs::path target = fs::path(out_dir).lexically_normal();
  if (!target.has_filename()) target = target.parent_path();  // "dir/" names dir
  const fs::path partial =
      target.parent_path() / ("." + target.filename().string() + ".partial" + std::to_string(::getpid()));
  fs::remove_all(partial);
  try {
    Synthesize(model, options, partial.string(), progress);
    if (finish) finish(partial.string());
  } catch (...) {
    fs::remove_all(partial);
    throw;
  }
  if (made_meanwhile && made_meanwhile()) {
    fs::remove_all(partial);
    return;
  }
  fs::remove_all(target);  // the stale sequence this one replaces
  std::error_code error;
  fs::rename(partial, target, error);
  if (error) {
    fs::remove_all(partial);
    if (made_meanwhile && made_meanwhile()) return;
    throw std::runtime_error(out_dir + ": cannot move the synthesized sequence into place: " + error.message());
  }
}

}  // namespace mocap
