// Body model plugin "cone_body": the HumanEva-I style body of truncated (elliptic) cones,
// 10 links / 25 DOF, or 12 links / 27 DOF with `ankles`, and one link / 3 DOF more with `chest`
// (docs/method.md §1).
#include <cmath>

#include "mocap/plugin.h"
#include "mocap/skeleton.h"

namespace mocap {
namespace {

// Cross-section of a tube (skeleton.h; the frontal axis is z for the foot).
using Ring = TubeRing;

struct ConeOptions {
  BodyDimensions dims;
  int segments = 12;  // vertices around each ring
  // Radii (mm) at the proximal and distal ends.
  double torso_radius_bottom = 125, torso_radius_top = 150, torso_depth = 95;
  double head_radius = 95;
  double upper_arm_radius = 50, lower_arm_radius = 38, wrist_radius = 28;
  double upper_leg_radius = 75, knee_radius = 52, ankle_radius = 38;
  double foot_radius = 40;
};

class ConeBodyModel final : public SkeletonBodyModel {
 public:
  explicit ConeBodyModel(const ConfigNode& node) : ConeBodyModel(Read(node)) {}

  const Mesh& RestMesh() const override { return rest_; }

  void PoseMesh(const State& x, Mesh* posed) const override {
    const auto t = ForwardKinematics(x);
    if (posed->triangles.size() != rest_.triangles.size()) *posed = rest_;
    for (size_t v = 0; v < local_.size(); ++v) {
      posed->vertices[v] = (t[rest_.vertex_link[v]] * local_[v]).cast<float>();
    }
  }

 private:
  explicit ConeBodyModel(const ConeOptions& o) : SkeletonBodyModel(o.dims), options_(o) {
    for (int link = 0; link < static_cast<int>(links().size()); ++link) AddTube(link, Rings(link));
    rest_.BuildEdges();
    PoseMesh(DefaultPose(), &rest_);
  }

  static ConeOptions Read(const ConfigNode& node) {
    ConfigReader r(node);
    ConeOptions o;
    o.dims.Read(&r);
    o.segments = r.Int("segments", o.segments, 4, 64);
    auto radius = [&](const char* key, double* v) { *v = r.Double(key, *v, 5, 500); };
    radius("torso_radius_bottom", &o.torso_radius_bottom);
    radius("torso_radius_top", &o.torso_radius_top);
    radius("torso_depth", &o.torso_depth);
    radius("head_radius", &o.head_radius);
    radius("upper_arm_radius", &o.upper_arm_radius);
    radius("lower_arm_radius", &o.lower_arm_radius);
    radius("wrist_radius", &o.wrist_radius);
    radius("upper_leg_radius", &o.upper_leg_radius);
    radius("knee_radius", &o.knee_radius);
    radius("ankle_radius", &o.ankle_radius);
    radius("foot_radius", &o.foot_radius);
    r.Finish();
    return o;
  }

  // The rigid torso's rings over its whole length.
  std::vector<Ring> TorsoRings() const {
    const ConeOptions& o = options_;
    return {{0, o.torso_radius_bottom, o.torso_depth},
            {0.55, o.torso_radius_bottom * 1.02, o.torso_depth * 0.95},
            {0.92, o.torso_radius_top, o.torso_depth},
            {1, o.torso_radius_top * 0.55, o.torso_depth * 0.6}};
  }

  std::vector<Ring> Rings(int link) const {
    const ConeOptions& o = options_;
    if (chest_link() >= 0 && (link == kTorso || link == chest_link())) {
      // Cut at the spine joint: the rings below for the torso, those above for the chest.
      return CutTubeRings(TorsoRings(), dimensions().chest_height / dimensions().torso_length,
                          link != kTorso);
    }
    switch (link) {
      case kTorso:
        return TorsoRings();
      case kHead:
        return {{0, 0.5 * o.head_radius, 0.5 * o.head_radius},
                {0.3, 0.85 * o.head_radius, 0.95 * o.head_radius},
                {0.75, o.head_radius * 0.9, o.head_radius},
                {1, 0.45 * o.head_radius, 0.5 * o.head_radius}};
      case kLeftUpperArm:
      case kRightUpperArm:
        return {{0, o.upper_arm_radius, o.upper_arm_radius},
                {1, o.lower_arm_radius, o.lower_arm_radius}};
      case kLeftLowerArm:
      case kRightLowerArm:
        return {{0, o.lower_arm_radius, o.lower_arm_radius}, {1, o.wrist_radius, o.wrist_radius}};
      case kLeftUpperLeg:
      case kRightUpperLeg:
        return {{0, o.upper_leg_radius, o.upper_leg_radius}, {1, o.knee_radius, o.knee_radius}};
      case kLeftLowerLeg:
      case kRightLowerLeg:
        return {{0, o.knee_radius, o.knee_radius}, {1, o.ankle_radius, o.ankle_radius}};
      default:  // feet: flatter than wide
        return {{0, o.foot_radius, o.foot_radius * 0.8},
                {1, o.foot_radius * 0.8, o.foot_radius * 0.5}};
    }
  }

  // A closed tube along the link's axis through `rings`, with a centre vertex closing each end.
  void AddTube(int link, const std::vector<Ring>& rings) {
    const int n = options_.segments;
    const double len = LinkLength(link);
    const Eigen::Vector3d axis = LinkAxis(link);
    // Lateral directions: x and the axis-perpendicular remaining direction.
    const Eigen::Vector3d u = Eigen::Vector3d::UnitX();
    const Eigen::Vector3d w = axis.cross(u).normalized();
    const int base = static_cast<int>(local_.size());
    for (const Ring& ring : rings) {
      for (int k = 0; k < n; ++k) {
        const double phi = 2 * M_PI * k / n;
        AddVertex(link, axis * (ring.t * len) + u * (ring.rx * std::cos(phi)) +
                            w * (ring.ry * std::sin(phi)));
      }
    }
    const int bottom = AddVertex(link, axis * (rings.front().t * len));
    const int top = AddVertex(link, axis * (rings.back().t * len));
    const int nr = static_cast<int>(rings.size());
    // Consistent outward winding (counter-clockwise seen from outside) so face normals point out.
    for (int r = 0; r + 1 < nr; ++r) {
      for (int k = 0; k < n; ++k) {
        const int a = base + r * n + k, b = base + r * n + (k + 1) % n;
        const int c = a + n, d = b + n;
        AddTriangle(link, a, c, b);
        AddTriangle(link, b, c, d);
      }
    }
    for (int k = 0; k < n; ++k) {
      AddTriangle(link, bottom, base + k, base + (k + 1) % n);
      AddTriangle(link, top, base + (nr - 1) * n + (k + 1) % n, base + (nr - 1) * n + k);
    }
  }

  int AddVertex(int link, const Eigen::Vector3d& p) {
    local_.push_back(p);
    rest_.vertices.push_back(p.cast<float>());
    rest_.vertex_link.push_back(link);
    return static_cast<int>(local_.size()) - 1;
  }
  // Orients the triangle outward using the link axis (a tube is star-shaped around it).
  void AddTriangle(int link, int a, int b, int c) {
    const Eigen::Vector3d n = (local_[b] - local_[a]).cross(local_[c] - local_[a]);
    const Eigen::Vector3d centroid = (local_[a] + local_[b] + local_[c]) / 3;
    const Eigen::Vector3d axis = LinkAxis(link);
    const double len = LinkLength(link);
    double s = std::max(0.0, std::min(len, centroid.dot(axis)));
    Eigen::Vector3d out = centroid - axis * s;
    if (out.norm() < 1e-9) out = centroid.dot(axis) > len / 2 ? axis : -axis;
    if (n.dot(out) < 0) std::swap(b, c);
    rest_.triangles.emplace_back(a, b, c);
  }

  ConeOptions options_;
  Mesh rest_;
  std::vector<Eigen::Vector3d> local_;  // vertex positions in their link's frame
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN(
    "model", BodyModel, mocap::ConeBodyModel, "cone_body",
    "HumanEva-I style body of truncated cones: 10 links / 25 DOF, or 12 / 27 with ankles",
    "ankles (false): add 1-DOF feet (12 links / 27 DOF)\n"
    "chest (false): add a 3-DOF spine joint chest_height (210 mm) above the pelvis\n"
    "segments (12): vertices around each cone\n"
    "torso_length, head_length, upper_arm_length, ... (mm): segment lengths\n"
    "torso_radius_bottom, head_radius, upper_leg_radius, ... (mm): cone radii")
