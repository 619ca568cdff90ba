// Motion capture clips in the BVH format, and what the framework takes from them: joint
// transforms in the world frame (mm, z up), resampling, and the HumanEva endpoints.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "mocap/body_model.h"

namespace mocap {

struct BvhJoint {
  std::string name;  // "End Site" joints are named "<parent>_End"
  int parent = -1;
  Eigen::Vector3d offset;             // in the parent's frame, file units
  std::vector<std::string> channels;  // e.g. "Xposition", "Zrotation" (file order)
  int channel_offset = 0;             // index of the first channel in a frame's values
};

struct BvhClip {
  std::vector<BvhJoint> joints;  // parents first
  // Seconds per frame. Writers print it with few digits (CMU: ".0083333"); ReadBvh snaps a rate
  // within 1e-4 (relative) of a whole number of Hz to it, so that 120 -> 60 Hz hits whole frames.
  double frame_time = 1.0 / 120;
  int channel_count = 0;                    // values per frame (sum of the joints' channels)
  std::vector<std::vector<double>> frames;  // channel values per frame (degrees, file units)

  int JointIndex(const std::string& name) const;  // -1 if absent
  double fps() const { return 1.0 / frame_time; }
};

// Limits of what ReadBvh accepts. Real skeletons nest ~10 joints deep and clips last minutes at
// 120 Hz; the limits stop a hostile file from exhausting the stack or the memory.
constexpr int kMaxBvhDepth = 256;          // joints from the root to the deepest one
constexpr int kMaxBvhFrames = 10000000;    // about 23 hours at 120 Hz
constexpr double kMinBvhFrameTime = 1e-6;  // seconds per frame: 1 MHz
constexpr double kMaxBvhFrameTime = 3600;  // one frame an hour
constexpr double kMaxBvhValue = 1e7;       // any channel value (degrees or file units)

// Parses a BVH file. Errors name the file and line ("clip.bvh:12: expected OFFSET"). Besides
// the syntax, it refuses the limits above, a "Frames:" count beyond the lines in the file,
// channel counts outside 0..6, non-finite numbers and motion lines of the wrong length.
BvhClip ReadBvh(const std::string& path);
// The same from text; `source_name` stands for the file in errors (for fuzz targets, tests).
BvhClip ParseBvhText(const std::string& text, const std::string& source_name);

// How a clip's coordinates become the framework's world (mm, z up, the subject at zero rotation
// facing +y with its right side at +x; skeleton.h): p_world = axes * (unit_mm * p_file).
//
// What the clips show (bvh_test.cc checks it on CMU 12_03_walk): BVH files are y up, and at zero
// rotation the subject faces file +z with its LEFT side at file +x (CMU LeftUpLeg and Boxing_Toes
// LeftHip have x > 0, the toes have z > 0, and 12_03_walk travels along file +z). Hence the
// default axes map (x, y, z)_file -> (-x, z, y)_world: forward +z -> +y, up +y -> +z, left +x ->
// -x. That matrix has det +1 (a rotation by 180 degrees about (0, 1, 1)), so left and right are
// kept; a plain (x, -z, y) would turn the subject to face -y.
struct BvhFrameConvention {
  double unit_mm = 1.0;  // one file unit in mm: CMU kCmuUnitMm, Boxing_Toes 10 (cm)
  Eigen::Matrix3d axes;  // file axes -> world axes; must be a rotation (checked where used)
  BvhFrameConvention();  // the default axes above, unit_mm = 1
  explicit BvhFrameConvention(double unit);
};
// The cgspeed CMU conversion's length unit: 1/0.45 inch = 0.056444 m.
constexpr double kCmuUnitMm = 56.444;

// Global transform of every joint (world frame, mm) at a (possibly fractional) frame in
// [0, frames - 1]. A joint's local transform is Translate(offset + position channels) * R with R
// the product of its rotation channels in file order ("Zrotation Yrotation Xrotation" -> Rz Ry
// Rx, degrees). Fractional frames slerp each joint's local rotation and interpolate positions
// linearly. The returned frames are the file's joint frames re-expressed in world axes (rotation
// axes * R_file * axes^T, translation axes * unit_mm * t_file), so that all-zero channels
// give identity rotations, like the skeleton at zero rotation. Throws std::out_of_range for a
// frame outside the clip and std::invalid_argument for axes that are not a rotation.
std::vector<Eigen::Isometry3d> BvhGlobalTransforms(const BvhClip& clip, double frame,
                                                   const BvhFrameConvention& convention);

// Frame positions of `count` frames at `fps` starting at clip frame `first` (for resampling a
// 120 Hz clip to HumanEva's 60 Hz: fractional clip frames first + k * clip.fps() / fps; values
// within 1e-9 of a whole frame are snapped to it). Throws std::out_of_range when the last
// position lies beyond the clip's last frame.
std::vector<double> ResampleFrames(const BvhClip& clip, int first, int count, double fps);

// Which clip joint stands for each HumanEva endpoint (docs/method.md §6): a table from endpoint
// name (EndpointName) to joint name. The default is chosen from the joint names present:
//   endpoint                         CMU (LeftUpLeg present)   Boxing_Toes (LeftHip present)
//   torsoProximal, headProximal      Neck (thorax)             Neck
//   torsoDistal (pelvis)             LeftUpLeg+RightUpLeg      LeftHip+RightHip
//   headDistal                       Head_End (top of head)    Head_End
//   upperArmProximal                 LeftArm (shoulder)        LeftShoulder
//   upperArmDistal, lowerArmProximal LeftForeArm (elbow)       LeftElbow
//   lowerArmDistal                   LeftHand (wrist)          LeftWrist
//   upperLegProximal                 LeftUpLeg (hip)           LeftHip
//   upperLegDistal, lowerLegProximal LeftLeg (knee)            LeftKnee
//   lowerLegDistal                   LeftFoot (ankle)          LeftAnkle
// and the same with Right. Each segment's distal endpoint is the next one's proximal joint.
// A value "A+B" is the mean of the joints' positions: the pelvis is the middle of the hip line
// (CMU's root "Hips" lies 76 mm behind it, out of reach of a torso whose pelvis is on its axis).
// Throws std::runtime_error for any other naming.
using EndpointJointMap = std::map<std::string, std::string>;
EndpointJointMap DefaultEndpointMap(const BvhClip& clip);
// The 20 endpoints (mm, world) at a frame; endpoints absent from `map` are NaN, "A+B" values the
// mean of joints A and B. Throws naming a mapped joint the clip lacks or a key that is no
// endpoint name.
Endpoints BvhEndpoints(const BvhClip& clip, double frame, const BvhFrameConvention& convention,
                       const EndpointJointMap& map);

}  // namespace mocap
