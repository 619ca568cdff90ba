// The body model interface: a kinematic tree of rigid links whose degrees of freedom make up the
// state vector, one block (subspace X_i, paper §3.2) per link.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "mocap/types.h"

namespace mocap {

// How one coordinate of the state behaves, so that search methods diffuse and average it right.
enum class DofKind {
  kTranslation,  // mm, arithmetic mean
  kRotation,     // rad, part of a 3-DOF Euler block (ZXY) starting at the link's dof_offset
  kHinge,        // rad, a 1-DOF joint angle, arithmetic mean
};

// The unit in which priors, temporal terms and their options measure a coordinate: 100 mm of
// translation weigh as 1 rad of rotation.
inline double StateUnit(DofKind kind) { return kind == DofKind::kTranslation ? 100.0 : 1.0; }

struct LinkInfo {
  std::string name;    // "torso", "head", "left_upper_arm", ...
  int parent = -1;     // index into links, -1 for the root (torso)
  int dof_offset = 0;  // first coordinate of this link's block in the state
  int dof_count = 0;
};

// The 20 HumanEva endpoints (proximal and distal end of 10 segments, docs/method.md §6), in this
// order. Models without a segment (none today) return NaN for it.
enum Endpoint : int {
  kTorsoProximal,
  kTorsoDistal,
  kHeadProximal,
  kHeadDistal,
  kLeftUpperArmProximal,
  kLeftUpperArmDistal,
  kLeftLowerArmProximal,
  kLeftLowerArmDistal,
  kRightUpperArmProximal,
  kRightUpperArmDistal,
  kRightLowerArmProximal,
  kRightLowerArmDistal,
  kLeftUpperLegProximal,
  kLeftUpperLegDistal,
  kLeftLowerLegProximal,
  kLeftLowerLegDistal,
  kRightUpperLegProximal,
  kRightUpperLegDistal,
  kRightLowerLegProximal,
  kRightLowerLegDistal,
  kNumEndpoints
};
const char* EndpointName(int endpoint);
using Endpoints = Eigen::Matrix<double, 3, kNumEndpoints>;  // columns in Endpoint order, mm

class BodyModel {
 public:
  BodyModel() = default;
  BodyModel(const BodyModel&) = delete;
  BodyModel& operator=(const BodyModel&) = delete;
  virtual ~BodyModel();

  // links()[0] is the root. Parents usually come before their children, but not always (the
  // skeleton's optional chest is appended last and carries the head and arms, skeleton.h):
  // walk the tree in TopologicalOrder(links()).
  virtual const std::vector<LinkInfo>& links() const = 0;
  virtual int StateSize() const = 0;
  virtual const std::vector<DofKind>& dof_kinds() const = 0;
  // Box joint limits per coordinate (mm or rad). Search methods reflect samples back inside.
  virtual const Eigen::VectorXd& lower_limits() const = 0;
  virtual const Eigen::VectorXd& upper_limits() const = 0;
  // A neutral standing pose at the origin.
  virtual State DefaultPose() const = 0;

  // World transform of every link's frame (mm): T_i = T_parent(i) * Offset_i * R_i(X_i).
  virtual std::vector<Eigen::Isometry3d> ForwardKinematics(const State& x) const = 0;
  // The link whose frame each HumanEva endpoint is rigidly attached to.
  virtual int EndpointLink(int endpoint) const = 0;
  // The model's own 20 endpoints in world coordinates (mm).
  virtual Endpoints ComputeEndpoints(const State& x) const = 0;

  // The surface, posed: topology is fixed per model (edges built), vertices move with x.
  virtual const Mesh& RestMesh() const = 0;
  virtual void PoseMesh(const State& x, Mesh* posed) const = 0;

  // Convenience: the index of a link by name, -1 if absent.
  int LinkIndex(const std::string& name) const;
  // Reflects every coordinate into [lower, upper] (mirror at the bounds, docs/method.md §1); a
  // full turn wraps instead.
  void ReflectIntoLimits(State* x) const;
  // Whether coordinate d is an angle whose limits span a full turn (the body's heading): +pi and
  // -pi are the same rotation, so differences of it are taken modulo 2 pi, and it has no bound.
  bool FullTurn(int d) const;
  // a - b for coordinate d, modulo 2 pi into [-pi, pi] for a full turn.
  double Difference(int d, double a, double b) const;
};

// The links root first, every parent before its children (breadth first from links[0]).
std::vector<int> TopologicalOrder(const std::vector<LinkInfo>& links);

// R = Rz(a) Rx(b) Ry(c) for the Euler block (a, b, c): the state's 3-DOF rotation convention.
Eigen::Matrix3d EulerZXYToMatrix(double a, double b, double c);
// The inverse (returns a in (-pi, pi], b in [-pi/2, pi/2], c in (-pi, pi]).
Eigen::Vector3d MatrixToEulerZXY(const Eigen::Matrix3d& r);

}  // namespace mocap
