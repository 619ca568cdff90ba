// The articulated human skeleton shared by the body-model plugins: 10 links / 25 DOF
// (HumanEva-I) or, with ankles, 12 links / 27 DOF (HumanEva-II), docs/method.md §1; with the
// optional chest one link and 3 DOF more.
//
// Frames: world z is up (mm). The body faces +y at zero rotation, its right side is +x.
// torso     6 DOF  (tx, ty, tz, a, b, c): origin at the pelvis, extends up +z to the neck
// head      3 DOF  Euler ZXY at the neck, extends up
// upper arm 3 DOF  at the shoulder, hangs down -z; lower arm 1 DOF elbow (flexion to +y)
// upper leg 3 DOF  at the hip, hangs down -z (flexion b > 0 swings forward); lower leg 1 DOF knee
// foot      1 DOF  ankle (12-link model only), points forward +y
// chest     3 DOF  optional: a spine joint chest_height above the pelvis splits the torso; the
//                  chest carries the neck, head and arms, so the shoulders can turn and bend
//                  against the hips. It is the last link (its index is chest_link(), its block
//                  the state's last three coordinates), so every other link and coordinate keeps
//                  its place, and a state without it is the same pose with a straight spine.
// 3-DOF blocks are Euler ZXY: R = Rz(a) Rx(b) Ry(c).
#pragma once

#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/config.h"

namespace mocap {

// Segment lengths and joint offsets, mm.
struct BodyDimensions {
  double torso_length = 520;  // pelvis to neck
  double head_length = 240;   // neck to top of head
  double shoulder_half_width = 185;
  double shoulder_height = 470;  // above the pelvis
  double hip_half_width = 95;
  double hip_drop = 60;  // hip joints below the pelvis
  double upper_arm_length = 290;
  double lower_arm_length = 260;
  double upper_leg_length = 430;
  double lower_leg_length = 420;
  double foot_length = 180;   // ankle to toe (12-link model)
  bool ankles = false;        // 12 links / 27 DOF when true
  bool chest = false;         // one link / 3 DOF more: the spine joint
  double chest_height = 210;  // spine joint above the pelvis, along the torso (with chest)

  // Reads the keys of this struct from `reader` (same names); ranges checked.
  void Read(ConfigReader* reader);
  // The ten lengths measured from a subject's ground truth (FitDimensions), by Read's keys:
  // a sequence's extra.subject_dimensions. foot_length, ankles and the chest are the model's,
  // not included.
  Json MeasuredToJson() const;
};

enum SkeletonLink : int {
  kTorso,
  kHead,
  kLeftUpperArm,
  kLeftLowerArm,
  kRightUpperArm,
  kRightLowerArm,
  kLeftUpperLeg,
  kLeftLowerLeg,
  kRightUpperLeg,
  kRightLowerLeg,
  kLeftFoot,
  kRightFoot
  // The chest has no fixed index: SkeletonBodyModel::chest_link().
};

// Everything of BodyModel but the surface; plugins add the mesh.
class SkeletonBodyModel : public BodyModel {
 public:
  explicit SkeletonBodyModel(const BodyDimensions& dimensions);
  ~SkeletonBodyModel() override;

  const std::vector<LinkInfo>& links() const override { return links_; }
  int StateSize() const override { return state_size_; }
  const std::vector<DofKind>& dof_kinds() const override { return kinds_; }
  const Eigen::VectorXd& lower_limits() const override { return lower_; }
  const Eigen::VectorXd& upper_limits() const override { return upper_; }
  State DefaultPose() const override;
  std::vector<Eigen::Isometry3d> ForwardKinematics(const State& x) const override;
  int EndpointLink(int endpoint) const override;
  Endpoints ComputeEndpoints(const State& x) const override;

  const BodyDimensions& dimensions() const { return dims_; }
  // The chest's link index, -1 without one.
  int chest_link() const { return chest_link_; }
  // The link that carries the head and the arms: the chest, or the torso without one.
  int upper_body_link() const { return chest_link_ >= 0 ? chest_link_ : kTorso; }
  // Length of a link along its axis, and its unit axis in its own frame.
  double LinkLength(int link) const;
  Eigen::Vector3d LinkAxis(int link) const;
  // The endpoint's position in its link's frame.
  Eigen::Vector3d EndpointLocal(int endpoint) const;

 private:
  struct Joint {
    Eigen::Vector3d offset;      // joint position in the parent frame (mm)
    Eigen::Vector3d hinge_axis;  // for 1-DOF joints
  };
  BodyDimensions dims_;
  std::vector<LinkInfo> links_;
  std::vector<Joint> joints_;
  std::vector<DofKind> kinds_;
  Eigen::VectorXd lower_, upper_;
  int state_size_ = 0;
  int chest_link_ = -1;
  std::vector<int> order_;  // TopologicalOrder(links_)
};

// Cross-section of a body tube at a fraction t of its link's length: half-widths along the
// link's lateral (x) and frontal axes, mm. Both model plugins sweep their surfaces through these.
struct TubeRing {
  double t, rx, ry;
};
// The ring at t, linearly between its neighbours of `rings` (increasing t; clamped at the ends).
TubeRing InterpolateTubeRing(const std::vector<TubeRing>& rings, double t);
// The rings of a tube over [0, 1] cut at `split` (with a chest, the rigid torso's rings cut at the
// spine joint): those below rescaled onto [0, 1] for the lower part, or those above for the upper
// one, each closed by the ring interpolated at the cut.
std::vector<TubeRing> CutTubeRings(const std::vector<TubeRing>& rings, double split, bool upper);

// A state of `model`'s skeleton without its chest (a straight spine; e.g. a sequence's true
// states, fitted with the rigid torso) as a state of `model`: the chest's block appended as
// zeros, the same pose. A state of the model's own size, or of a model without a chest, is
// returned as it is (callers compare sizes).
State StateForModel(const BodyModel& model, const State& x);
// Whether a state of `size` coordinates is one of `model` (as it is, or by StateForModel).
bool StateFitsModel(const BodyModel& model, int size);

// The skeleton alone, without a surface: for kinematics (inverse kinematics of ground truth,
// link names and joint positions before a surface exists). RestMesh is empty.
class KinematicSkeleton final : public SkeletonBodyModel {
 public:
  explicit KinematicSkeleton(const BodyDimensions& dimensions) : SkeletonBodyModel(dimensions) {}
  ~KinematicSkeleton() override;
  const Mesh& RestMesh() const override { return mesh_; }
  void PoseMesh(const State&, Mesh*) const override {}

 private:
  Mesh mesh_;
};

}  // namespace mocap
