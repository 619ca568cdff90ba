// Body model plugin "skinned_mesh": the tracking skeleton of skeleton.h (12 links / 27 DOF, or
// 10 / 25 without ankles, one link / 3 DOF more with the chest) whose surface is a skinned mesh,
// either loaded (e.g. the MakeHuman body of shared/data/makehuman-male) or generated
// (GenerateSkinnedMesh, the default, so that nothing outside the project is needed).
//
// The mesh's own skeleton has many more bones than the tracker has links. Each bone is mapped
// onto one link and moves rigidly with it; linear blend skinning then deforms the surface
// smoothly across the joints. With the rest state X_rest (the tracking state whose links point
// along the mesh's bones in the mesh's rest pose), bone b follows
//   M_b(x) = T_link(b)(x) * T_link(b)(X_rest)^-1 * T(q_b - head_b),
// where q_b is where the bone's head belongs on the model at X_rest. A vertex is labelled with
// the link of its dominant bone (the paper's labels "obtained from the skinning parameters").
//
// By default the skeleton's dimensions are fitted to the mesh's skeleton so that its joints
// coincide with the mesh's joints (FitMeshJoints); then q_b = head_b and posing at X_rest
// reproduces the loaded mesh exactly. Explicit dimension options override the fit, and the mesh
// is retargeted to them as the mocap synthesis does with a clip's subject (RetargetShifts):
// every bone's head goes to the corresponding point of the model (a link-starting bone's to
// the model's joint), so the surface follows the model's skeleton, stretched or compressed
// across the joints by the skinning blend.
#include "mocap/skinned_mesh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "mocap/plugin.h"
#include "mocap/skeleton.h"

namespace mocap {
namespace {

// The links' names in order: what BoneLinks and ApplyGirth take.
std::vector<std::string> LinkNames(const std::vector<LinkInfo>& links) {
  std::vector<std::string> names;
  for (const LinkInfo& l : links) names.push_back(l.name);
  return names;
}

constexpr double kDeg = M_PI / 180.0;

// Many mesh bones map onto one tracking link: BoneLinks (skinned_mesh.h), the rule the mocap
// synthesizer renders its clothing and labels with too; the "bone_map" option overrides entries.

// The mesh's joints (world mm, rest pose) that the skeleton is fitted to; index 0 = left.
struct MeshJoints {
  Eigen::Vector3d pelvis, neck, head_axis;  // head_axis: unit, neck -> top of the head
  Eigen::Matrix3d torso;                    // rest torso frame (columns x right, y front, z up)
  Eigen::Vector3d shoulder[2], elbow[2], wrist[2], hip[2], knee[2], ankle[2], toe_dir[2];
};

struct Prepared {
  BodyDimensions dims;
  bool generate = true;
  double girth = 1.0;  // ApplyGirth's factor, on the loaded or the generated surface
  int segments = 16;
  int target_triangles = 0;
  bool mesh_default_pose = false;
  SkinnedMesh skin;            // loaded and placed (empty when generated)
  std::vector<int> bone_link;  // per bone
  std::vector<int> top_bone;   // per link: its bone nearest the root
  MeshJoints joints;
  BodyDimensions fitted;  // the dimensions fitted to the mesh (before explicit options)
};

// Per link, the bone mapped to it nearest the root ("top bone"), -1 if none.
std::vector<int> TopBones(const SkinnedMesh& skin, const std::vector<int>& bone_link,
                          int num_links) {
  std::vector<int> depth(skin.bones.size(), 0);
  std::vector<int> top(num_links, -1);
  for (size_t b = 0; b < skin.bones.size(); ++b) {
    if (skin.bones[b].parent >= 0) depth[b] = depth[skin.bones[b].parent] + 1;
    const int l = bone_link[b];
    if (top[l] < 0 || depth[b] < depth[top[l]]) top[l] = static_cast<int>(b);
  }
  return top;
}

// Fits the dimensions and records the joints. The rules, per link, use its "top bone" (the
// bone mapped to it nearest the root: LeftArm for left_upper_arm, LeftForeArm for
// left_lower_arm, ...):
//   pelvis     = head of the torso's top bone (Hips). The Hips head rather than the midpoint
//                of the hip joints: the torso link then starts where the mesh's root bone
//                does, and hip_drop (here ~24 mm) carries the difference.
//   neck       = head of the head's top bone (Neck).
//   spine      = head of the chest's top bone (Spine), with a chest: chest_height is its height
//                along the torso frame's z.
//   shoulder, elbow, hip, knee = heads of the top bones of upper arm, lower arm, upper leg,
//                lower leg; ankle = head of the foot's top bone (LeftFoot), or without ankles
//                the tail of the lower leg's top bone (LeftLeg's tail = LeftFoot's head).
//   wrist      = tail of the lower arm's top bone (LeftForeArm's tail = LeftHand's head).
//   head top   = the head vertices' highest point along the neck -> top direction, which is
//                taken from the neck to the mean of the head vertices within 15 mm of the top.
//   toe        = the foot vertices' farthest extent from the ankle along the foot's top bone.
// The torso frame: z from pelvis to neck, x (the subject's right) from the left to the right
// shoulders and hips. Lengths are means of both sides (the skeleton is symmetric); the joint
// offsets are read in the torso frame.
void FitMeshJoints(const SkinnedMesh& skin, const std::vector<int>& bone_link,
                   const std::vector<LinkInfo>& links, bool ankles, const ConfigNode& where,
                   MeshJoints* j, BodyDimensions* d) {
  const int num_links = static_cast<int>(links.size());
  const std::vector<int> top = TopBones(skin, bone_link, num_links);
  for (int l = 0; l < num_links; ++l) {
    if (top[l] < 0) {
      where.Fail("no bone of the mesh maps to link '" + links[l].name + "'; name one in bone_map");
    }
  }
  auto head = [&](int link) { return skin.bones[top[link]].head; };
  auto tail = [&](int link) { return skin.bones[top[link]].tail; };
  std::vector<std::vector<Eigen::Vector3d>> link_vertices(num_links);
  for (size_t v = 0; v < skin.mesh.vertices.size(); ++v) {
    link_vertices[bone_link[skin.mesh.vertex_link[v]]].push_back(
        skin.mesh.vertices[v].cast<double>());
  }

  j->pelvis = head(kTorso);
  j->neck = head(kHead);
  const int ua[2] = {kLeftUpperArm, kRightUpperArm}, la[2] = {kLeftLowerArm, kRightLowerArm};
  const int ul[2] = {kLeftUpperLeg, kRightUpperLeg}, ll[2] = {kLeftLowerLeg, kRightLowerLeg};
  const int ft[2] = {kLeftFoot, kRightFoot};
  for (int s = 0; s < 2; ++s) {
    j->shoulder[s] = head(ua[s]);
    j->elbow[s] = head(la[s]);
    j->wrist[s] = tail(la[s]);
    j->hip[s] = head(ul[s]);
    j->knee[s] = head(ll[s]);
    j->ankle[s] = ankles ? head(ft[s]) : tail(ll[s]);
    j->toe_dir[s] = ankles ? Eigen::Vector3d((tail(ft[s]) - head(ft[s])).normalized())
                           : Eigen::Vector3d::UnitY();
  }
  const Eigen::Vector3d z = (j->neck - j->pelvis).normalized();
  const Eigen::Vector3d lateral = (j->shoulder[1] - j->shoulder[0]) + (j->hip[1] - j->hip[0]);
  const Eigen::Vector3d x = (lateral - z * z.dot(lateral)).normalized();
  j->torso.col(0) = x;
  j->torso.col(1) = z.cross(x);
  j->torso.col(2) = z;

  // Head: axis towards the top of the head, length to its highest vertex.
  const auto& hv = link_vertices[kHead];
  if (hv.empty()) where.Fail("no vertex of the mesh belongs to the head");
  double head_length = 0;
  HeadTop(hv, j->neck, z, &j->head_axis, &head_length);

  const Eigen::Matrix3d rt = j->torso.transpose();
  Eigen::Vector3d sh[2], hp[2];
  for (int s = 0; s < 2; ++s) {
    sh[s] = rt * (j->shoulder[s] - j->pelvis);
    hp[s] = rt * (j->hip[s] - j->pelvis);
  }
  auto mean_length = [](const Eigen::Vector3d* a, const Eigen::Vector3d* b) {
    return 0.5 * ((b[0] - a[0]).norm() + (b[1] - a[1]).norm());
  };
  d->torso_length = (j->neck - j->pelvis).norm();
  d->head_length = head_length;
  d->shoulder_half_width = 0.5 * (sh[1].x() - sh[0].x());
  d->shoulder_height = 0.5 * (sh[0].z() + sh[1].z());
  d->hip_half_width = 0.5 * (hp[1].x() - hp[0].x());
  d->hip_drop = -0.5 * (hp[0].z() + hp[1].z());
  d->upper_arm_length = mean_length(j->shoulder, j->elbow);
  d->lower_arm_length = mean_length(j->elbow, j->wrist);
  d->upper_leg_length = mean_length(j->hip, j->knee);
  d->lower_leg_length = mean_length(j->knee, j->ankle);
  // The spine joint: the head of the chest's top bone (Spine), along the torso's axis.
  const int chest =
      static_cast<int>(std::find_if(links.begin(), links.end(),
                                    [](const LinkInfo& l) { return l.name == "chest"; }) -
                       links.begin());
  if (chest < num_links) d->chest_height = (rt * (head(chest) - j->pelvis)).z();
  if (ankles) {
    double foot = 0;
    for (int s = 0; s < 2; ++s) {
      double extent = 0;
      for (const auto& p : link_vertices[ft[s]]) {
        extent = std::max(extent, (p - j->ankle[s]).dot(j->toe_dir[s]));
      }
      foot += 0.5 * extent;
    }
    if (foot > 0) d->foot_length = foot;
  }
}

// The dimensions' lengths and offsets, for comparing them.
std::vector<double> DimensionValues(const BodyDimensions& d) {
  return {d.torso_length,     d.head_length,      d.shoulder_half_width, d.shoulder_height,
          d.hip_half_width,   d.hip_drop,         d.upper_arm_length,    d.lower_arm_length,
          d.upper_leg_length, d.lower_leg_length, d.foot_length,         d.chest_height};
}

bool SameDimensions(const BodyDimensions& a, const BodyDimensions& b) {
  return DimensionValues(a) == DimensionValues(b);
}

// The largest relative departure of `d` from `fitted` (offsets near zero, e.g. hip_drop,
// relative to 100 mm).
double DimensionDeparture(const BodyDimensions& d, const BodyDimensions& fitted) {
  const std::vector<double> a = DimensionValues(d), f = DimensionValues(fitted);
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    worst = std::max(worst, std::abs(a[i] - f[i]) / std::max(std::abs(f[i]), 100.0));
  }
  return worst;
}

// With the mesh's own (fitted) dimensions the skeleton's joints miss the mesh's by a few mm
// (up to ~9 mm for MakeHuman: the knees bend sideways, the shoulders sit forward). Those misses
// are kept at the fitted dimensions (the mesh is reproduced exactly) and faded out linearly
// until the dimensions depart this much (relative) from the fitted ones, beyond which every
// link-starting bone's head sits exactly at the model's joint.
constexpr double kResidualFade = 0.05;

class SkinnedMeshModel final : public SkeletonBodyModel {
 public:
  explicit SkinnedMeshModel(const ConfigNode& node) : SkinnedMeshModel(Prepare(node)) {}

  State DefaultPose() const override {
    return mesh_default_pose_ ? x_rest_ : SkeletonBodyModel::DefaultPose();
  }
  const Mesh& RestMesh() const override { return rest_; }

  // Const and free of shared mutable state: safe to call from many threads at once.
  void PoseMesh(const State& x, Mesh* posed) const override {
    const auto t = ForwardKinematics(x);
    std::vector<Eigen::Isometry3d> m(group_link_.size());
    for (size_t g = 0; g < m.size(); ++g) m[g] = t[group_link_[g]] * group_from_rest_[g];
    SkinVertices(link_skin_, m, posed);
  }

 private:
  explicit SkinnedMeshModel(Prepared p)
      : SkeletonBodyModel(p.dims), mesh_default_pose_(p.mesh_default_pose) {
    SkinnedMesh skin;
    std::vector<int> bone_link;
    std::vector<Eigen::Vector3d> bone_shift;  // per bone: q_b - head_b (empty: all zero)
    if (p.generate) {
      // Generated at the skeleton's default pose, one bone per link: X_rest is that pose (set
      // first: the generator asks this model for its DefaultPose()).
      x_rest_ = SkeletonBodyModel::DefaultPose();
      skin = GenerateSkinnedMesh(*this, p.segments);
      for (size_t b = 0; b < skin.bones.size(); ++b) bone_link.push_back(static_cast<int>(b));
      if (p.girth != 1.0) ApplyGirth(p.girth, LinkNames(links()), &skin);
    } else {
      skin = std::move(p.skin);
      bone_link = std::move(p.bone_link);
      // The rest state's angles are fitted with the mesh's own dimensions: link directions do
      // not depend on lengths, so with other dimensions the same angles still point every link
      // along the mesh's bones (and with the fitted ones this is the old fit, bit for bit).
      const KinematicSkeleton fitted(p.fitted);
      x_rest_ = FitRestState(fitted, p.joints);
      if (!SameDimensions(p.dims, p.fitted)) {
        bone_shift = RetargetShifts(fitted, skin, bone_link, p.top_bone);
      }
    }
    if (p.target_triangles > 0) skin = Decimate(skin, p.target_triangles);

    const auto rest_frames = ForwardKinematics(x_rest_);
    std::vector<Eigen::Isometry3d> rest_inverse;  // T_link(X_rest)^-1
    for (const auto& f : rest_frames) rest_inverse.push_back(f.inverse());
    // Bones of one link with the same retargeting shift share a transform, so their weights
    // merge into one skinning group: the posed vertices are the same and the skinning loop runs
    // over fewer terms. Groups 0..num_links-1 are the links with no shift (without retargeting
    // the only ones); each distinct (link, shift) adds one.
    const int num_links = static_cast<int>(links().size());
    link_skin_.mesh = skin.mesh;
    auto add_group = [&](int l, const Eigen::Vector3d& shift) {
      SkinBone bone;
      bone.name = links()[l].name;
      bone.parent = links()[l].parent;
      bone.head = rest_frames[l].translation();
      bone.tail = rest_frames[l] * (LinkAxis(l) * LinkLength(l));
      link_skin_.bones.push_back(bone);
      group_link_.push_back(l);
      group_shift_.push_back(shift);
      Eigen::Isometry3d m = rest_inverse[l];
      if (!shift.isZero(0.0)) m = m * Eigen::Translation3d(shift);
      group_from_rest_.push_back(m);
      return static_cast<int>(group_link_.size()) - 1;
    };
    for (int l = 0; l < num_links; ++l) add_group(l, Eigen::Vector3d::Zero());
    std::vector<int> bone_group(bone_link.begin(), bone_link.end());
    for (size_t b = 0; b < bone_shift.size(); ++b) {
      const Eigen::Vector3d& shift = bone_shift[b];
      if (shift.isZero(0.0)) continue;
      int g = -1;
      for (size_t k = num_links; k < group_link_.size() && g < 0; ++k) {
        if (group_link_[k] == bone_link[b] && group_shift_[k] == shift) g = static_cast<int>(k);
      }
      bone_group[b] = g >= 0 ? g : add_group(bone_link[b], shift);
    }
    const int num_groups = static_cast<int>(group_link_.size());
    link_skin_.weights.resize(skin.weights.size());
    for (size_t v = 0; v < skin.weights.size(); ++v) {
      std::vector<float> w(num_groups, 0.f);
      for (const auto& [bone, weight] : skin.weights[v]) w[bone_group[bone]] += weight;
      for (int g = 0; g < num_groups; ++g) {
        if (w[g] > 0.f) link_skin_.weights[v].emplace_back(g, w[g]);
      }
      // The label is the link of the dominant bone, not the link of largest merged weight.
      link_skin_.mesh.vertex_link[v] = bone_link[skin.mesh.vertex_link[v]];
    }
    PoseMesh(DefaultPose(), &rest_);
  }

  // Retargeting to dimensions other than the fitted ones (`fitted` = the skeleton with them;
  // both at X_rest, whose link frames have the same rotations): bone b of link l moves rigidly
  // by q_b - head_b, where q_b maps its head from the fitted link segment to this model's.
  // In the link's frame (axis u, fitted length L_f, model length L_m) the head's coordinate a
  // along u becomes a * L_m / L_f on the segment, a - L_f + L_m beyond its end (hands, fingers)
  // and stays below its start; the perpendicular offset is kept. So a link-starting bone (the
  // link's top bone: Hips, Neck, LeftArm, LeftForeArm, LeftUpLeg, LeftLeg, LeftFoot) goes to
  // the model's joint (up to the faded fit residual, kResidualFade), LeftHand to the wrist, and
  // Spine, Spine1, the collars, fingers and toes to the corresponding points of the model.
  std::vector<Eigen::Vector3d> RetargetShifts(const SkeletonBodyModel& fitted,
                                              const SkinnedMesh& skin,
                                              const std::vector<int>& bone_link,
                                              const std::vector<int>& top_bone) const {
    const auto tf = fitted.ForwardKinematics(x_rest_);
    const auto tm = ForwardKinematics(x_rest_);
    const double fade =
        std::min(1.0, DimensionDeparture(dimensions(), fitted.dimensions()) / kResidualFade);
    std::vector<Eigen::Vector3d> shift(skin.bones.size());
    for (size_t b = 0; b < skin.bones.size(); ++b) {
      const int l = bone_link[b];
      const Eigen::Vector3d u = LinkAxis(l);
      const double lf = fitted.LinkLength(l), lm = LinkLength(l);
      Eigen::Vector3d p = tf[l].inverse() * skin.bones[b].head;  // in the fitted link's frame
      if (top_bone[l] == static_cast<int>(b)) p *= 1.0 - fade;   // the fit's residual
      const double a = p.dot(u);
      const double mapped = a <= 0 ? a : a <= lf ? a * lm / lf : a - lf + lm;
      shift[b] = tm[l] * (p + (mapped - a) * u) - skin.bones[b].head;
    }
    return shift;
  }

  static Prepared Prepare(const ConfigNode& node) {
    ConfigReader r(node);
    Prepared p;
    const bool ankles = r.Bool("ankles", true);
    p.dims.ankles = ankles;
    p.dims.chest = r.Bool("chest", false);
    const std::string mesh = r.String("mesh", "");
    const double unit_mm = r.Double("unit_mm", 1000.0, 1e-6, 1e9);
    p.target_triangles = r.Int("target_triangles", 0, 0, 100000000);
    p.segments = r.Int("segments", 16, 3, 256);
    p.mesh_default_pose = r.Choice("default_pose", "skeleton", {"skeleton", "mesh"}) == "mesh";
    // The subject broader or slimmer than the mesh (ApplyGirth): limb lengths and joints stay.
    p.girth = r.Double("girth", 1.0, 0.5, 2.0);
    const ConfigNode bone_map = r.Child("bone_map");
    if (!bone_map.json().is_null() && !bone_map.json().is_object()) {
      bone_map.Fail("must be an object {bone name: link name}");
    }
    const KinematicSkeleton bare(p.dims);
    const std::vector<LinkInfo>& links = bare.links();
    auto link_index = [&](const std::string& name) { return bare.LinkIndex(name); };

    p.generate = mesh.empty();
    if (p.generate) {
      if (!bone_map.json().is_null() && !bone_map.json().empty()) {
        bone_map.Fail("only applies to a loaded mesh (\"mesh\" is empty)");
      }
    } else {
      const ConfigNode mesh_node(node.json().at("mesh"), node.ChildPointer("mesh"));
      try {
        p.skin = LoadSkinnedMesh(mesh, unit_mm);
      } catch (const std::exception& e) {
        mesh_node.Fail(e.what());
      }
      // Placed standing on z = 0 with the root bone above the origin (a translation only):
      // mesh files put their origin anywhere, and the tracking world's floor is z = 0.
      float min_z = std::numeric_limits<float>::infinity();
      for (const auto& v : p.skin.mesh.vertices) min_z = std::min(min_z, v.z());
      const Eigen::Vector3d root = p.skin.bones.front().head;
      const Eigen::Vector3d shift(-root.x(), -root.y(), -min_z);
      for (auto& v : p.skin.mesh.vertices) v += shift.cast<float>();
      for (auto& b : p.skin.bones) {
        b.head += shift;
        b.tail += shift;
      }

      std::map<std::string, int> user;
      if (bone_map.json().is_object()) {
        for (auto it = bone_map.json().begin(); it != bone_map.json().end(); ++it) {
          const ConfigNode entry(it.value(), bone_map.ChildPointer(it.key()));
          if (!it.value().is_string()) entry.Fail("must be a link name (string)");
          const int l = link_index(it.value().get<std::string>());
          if (l < 0) {
            std::string names;
            for (const auto& li : links) names += (names.empty() ? "" : ", ") + li.name;
            entry.Fail("unknown link \"" + it.value().get<std::string>() + "\" (links: " + names +
                       ")");
          }
          if (p.skin.BoneIndex(it.key()) < 0) {
            entry.Fail("the mesh has no bone \"" + it.key() + "\"");
          }
          user[it.key()] = l;
        }
      }
      const std::vector<std::string> link_names = LinkNames(links);
      p.bone_link = BoneLinks(p.skin, link_names, user);
      FitMeshJoints(p.skin, p.bone_link, links, ankles, mesh_node, &p.joints, &p.dims);
      if (p.girth != 1.0) ApplyGirth(p.girth, link_names, &p.skin);
      p.top_bone = TopBones(p.skin, p.bone_link, static_cast<int>(links.size()));
    }
    p.fitted = p.dims;
    p.dims.Read(&r);  // explicit dimensions override the defaults or the fit
    r.Finish();
    return p;
  }

  // The hinge axis of a 1-DOF link in its parent's frame, read off the forward kinematics so
  // that it follows skeleton.cc rather than a copy of its table.
  static Eigen::Vector3d HingeAxis(const SkeletonBodyModel& sk, int link) {
    State x = sk.SkeletonBodyModel::DefaultPose();
    const int q = sk.links()[link].dof_offset;
    const int parent = sk.links()[link].parent;
    x[q] = 0;
    auto t0 = sk.ForwardKinematics(x);
    x[q] = 0.5;
    auto t1 = sk.ForwardKinematics(x);
    const Eigen::Matrix3d r0 = t0[parent].linear().transpose() * t0[link].linear();
    const Eigen::Matrix3d r1 = t1[parent].linear().transpose() * t1[link].linear();
    return Eigen::AngleAxisd(r0.transpose() * r1).axis();  // r1 = r0 * Rot(axis, 0.5)
  }

  // Levenberg-Marquardt on the limb's coordinates `dofs` (numeric Jacobian through the forward
  // kinematics), minimising the squared distances of the model points (link, point in the
  // link's frame) to their mesh targets; hinges stay within their limits.
  static void RefineLimb(const SkeletonBodyModel& sk, const std::vector<int>& dofs,
                         const std::vector<std::pair<int, Eigen::Vector3d>>& points,
                         const std::vector<Eigen::Vector3d>& targets, State* x) {
    const int n = static_cast<int>(dofs.size());
    const int m = 3 * static_cast<int>(points.size());
    auto residual = [&](const State& s) {
      const auto t = sk.ForwardKinematics(s);
      Eigen::VectorXd r(m);
      for (size_t i = 0; i < points.size(); ++i) {
        r.segment<3>(3 * i) = t[points[i].first] * points[i].second - targets[i];
      }
      return r;
    };
    auto clamp = [&](State* s) {
      for (int d : dofs) {
        if (sk.dof_kinds()[d] == DofKind::kHinge) {
          (*s)[d] = std::clamp((*s)[d], sk.lower_limits()[d], sk.upper_limits()[d]);
        }
      }
    };
    Eigen::VectorXd r = residual(*x);
    double lambda = 1e-3;
    for (int iter = 0; iter < 100 && lambda < 1e8; ++iter) {
      Eigen::MatrixXd jac(m, n);
      for (int k = 0; k < n; ++k) {
        State a = *x, b = *x;
        a[dofs[k]] += 1e-6;
        b[dofs[k]] -= 1e-6;
        jac.col(k) = (residual(a) - residual(b)) / 2e-6;
      }
      const Eigen::MatrixXd jtj = jac.transpose() * jac;
      const Eigen::VectorXd g = jac.transpose() * r;
      if (g.norm() < 1e-9) break;
      Eigen::MatrixXd a = jtj;
      a.diagonal() += lambda * (jtj.diagonal().array() + 1e-9).matrix();
      const Eigen::VectorXd step = a.ldlt().solve(-g);
      State trial = *x;
      for (int k = 0; k < n; ++k) trial[dofs[k]] += step[k];
      clamp(&trial);
      const Eigen::VectorXd rt = residual(trial);
      if (rt.squaredNorm() < r.squaredNorm()) {
        *x = trial;
        r = rt;
        lambda = std::max(lambda * 0.3, 1e-9);
        if (step.norm() < 1e-10) break;
      } else {
        lambda *= 10;
      }
    }
  }

  // The rest state X_rest: the torso at the pelvis with the mesh's torso frame. Every limb
  // starts from a closed form: its 3-DOF block points the link's axis exactly from the
  // proximal to the middle mesh joint (shoulder -> elbow, hip -> knee), and the twist about
  // that axis (sampled every 0.25 degrees) with the best hinge angles (closed form, within the
  // limits) points the child links closest to the mesh's next joints (the forearm to the wrist;
  // the shin to the ankle and the foot to the toes, length-weighted). For a clearly bent elbow
  // this is the plane of shoulder, elbow and wrist. A hinge cannot follow a knee that also
  // bends sideways (MakeHuman's legs: 3 degrees), so a small least-squares fit (RefineLimb)
  // then moves all the limb's coordinates to minimise the squared misses at the middle joint,
  // the distal joint and the toe together. The head's axis points to the top of the head with
  // the torso's twist.
  static State FitRestState(const SkeletonBodyModel& sk, const MeshJoints& j) {
    State x = State::Zero(sk.StateSize());
    const Eigen::Matrix3d& r0 = j.torso;
    x.segment<3>(0) = j.pelvis;
    x.segment<3>(3) = MatrixToEulerZXY(r0);
    // A frame with the given z axis and x as close to `hint` as z allows, then twisted by psi
    // about z.
    auto frame = [](const Eigen::Vector3d& z, const Eigen::Vector3d& hint, double psi) {
      Eigen::Vector3d x0 = hint - z * z.dot(hint);
      if (x0.norm() < 1e-9) x0 = z.unitOrthogonal();
      x0.normalize();
      const Eigen::Vector3d y0 = z.cross(x0);
      const Eigen::Vector3d xa = std::cos(psi) * x0 + std::sin(psi) * y0;
      Eigen::Matrix3d r;
      r.col(0) = xa;
      r.col(1) = z.cross(xa);
      r.col(2) = z;
      return r;
    };
    {
      const Eigen::Matrix3d rh = frame(j.head_axis, r0.col(0), 0.0);
      x.segment<3>(sk.links()[kHead].dof_offset) = MatrixToEulerZXY(r0.transpose() * rh);
    }
    std::vector<Eigen::Vector3d> hinge(sk.links().size(), Eigen::Vector3d::UnitX());
    for (size_t l = 0; l < sk.links().size(); ++l) {
      if (sk.links()[l].dof_count == 1) hinge[l] = HingeAxis(sk, static_cast<int>(l));
    }
    // Best hinge angle turning `rest_dir` (the child's axis at zero angle, in the parent frame
    // `r`) about the hinge onto `target` (world), clamped to the limits; adds the squared miss.
    auto best_hinge = [&](int link, const Eigen::Matrix3d& r, const Eigen::Vector3d& rest_dir,
                          const Eigen::Vector3d& target, double* cost) {
      const Eigen::Vector3d& axis = hinge[link];
      const Eigen::Vector3d t = r.transpose() * target;
      // Rot(axis, q) rest_dir = c_par + cos q c_perp + sin q (axis x c_perp)
      const Eigen::Vector3d perp = rest_dir - axis * axis.dot(rest_dir);
      const Eigen::Vector3d side = axis.cross(perp);
      const int k = sk.links()[link].dof_offset;
      const double q = std::clamp(std::atan2(t.dot(side), t.dot(perp)), sk.lower_limits()[k],
                                  sk.upper_limits()[k]);
      const Eigen::Vector3d got = Eigen::AngleAxisd(q, axis) * rest_dir;
      *cost += (got - t).squaredNorm();
      return q;
    };
    const int ua[2] = {kLeftUpperArm, kRightUpperArm}, la[2] = {kLeftLowerArm, kRightLowerArm};
    const int ul[2] = {kLeftUpperLeg, kRightUpperLeg}, ll[2] = {kLeftLowerLeg, kRightLowerLeg};
    const int ft[2] = {kLeftFoot, kRightFoot};
    const BodyDimensions& d = sk.dimensions();
    const Eigen::Vector3d down(0, 0, -1), forward(0, 1, 0);
    for (int s = 0; s < 2; ++s) {
      for (int limb = 0; limb < 2; ++limb) {
        const bool arm = limb == 0;
        const Eigen::Vector3d proximal = arm ? j.shoulder[s] : j.hip[s];
        const Eigen::Vector3d middle = arm ? j.elbow[s] : j.knee[s];
        const Eigen::Vector3d distal = arm ? j.wrist[s] : j.ankle[s];
        const int upper = arm ? ua[s] : ul[s], lower = arm ? la[s] : ll[s];
        const bool foot = !arm && d.ankles;
        const Eigen::Vector3d z = -(middle - proximal).normalized();  // links hang along -z
        const Eigen::Vector3d to_distal = (distal - middle).normalized();
        const double lower_len = arm ? d.lower_arm_length : d.lower_leg_length;
        double best_cost = std::numeric_limits<double>::infinity();
        double best_psi = 0;
        for (int step = -720; step < 720; ++step) {
          const double psi = step * 0.25 * kDeg;
          const Eigen::Matrix3d r = frame(z, r0.col(0), psi);
          double cost = 0;
          const double q = best_hinge(lower, r, down, to_distal, &cost);
          cost *= lower_len * lower_len;
          if (foot) {
            double foot_cost = 0;
            const Eigen::Matrix3d rl = r * Eigen::AngleAxisd(q, hinge[lower]).toRotationMatrix();
            best_hinge(ft[s], rl, forward, j.toe_dir[s], &foot_cost);
            cost += foot_cost * d.foot_length * d.foot_length;
          }
          if (cost < best_cost - 1e-12) {
            best_cost = cost;
            best_psi = psi;
          }
        }
        const Eigen::Matrix3d r = frame(z, r0.col(0), best_psi);
        double unused = 0;
        const double q = best_hinge(lower, r, down, to_distal, &unused);
        x.segment<3>(sk.links()[upper].dof_offset) = MatrixToEulerZXY(r0.transpose() * r);
        x[sk.links()[lower].dof_offset] = q;
        if (foot) {
          const Eigen::Matrix3d rl = r * Eigen::AngleAxisd(q, hinge[lower]).toRotationMatrix();
          x[sk.links()[ft[s]].dof_offset] = best_hinge(ft[s], rl, forward, j.toe_dir[s], &unused);
        }
        std::vector<int> dofs;
        for (int k = 0; k < 3; ++k) dofs.push_back(sk.links()[upper].dof_offset + k);
        dofs.push_back(sk.links()[lower].dof_offset);
        std::vector<std::pair<int, Eigen::Vector3d>> points = {
            {lower, Eigen::Vector3d::Zero()}, {lower, sk.LinkAxis(lower) * sk.LinkLength(lower)}};
        std::vector<Eigen::Vector3d> targets = {middle, distal};
        if (foot) {
          dofs.push_back(sk.links()[ft[s]].dof_offset);
          points.emplace_back(ft[s], sk.LinkAxis(ft[s]) * sk.LinkLength(ft[s]));
          targets.push_back(distal + j.toe_dir[s] * sk.LinkLength(ft[s]));
        }
        RefineLimb(sk, dofs, points, targets, &x);
      }
    }
    return x;
  }

  bool mesh_default_pose_ = false;
  State x_rest_;
  // Skinning groups (bones of one link with one shift): the link, the shift q_b - head_b and
  // T_link(X_rest)^-1 * T(shift); group g poses as T_link(x) * group_from_rest_[g].
  std::vector<int> group_link_;
  std::vector<Eigen::Vector3d> group_shift_;
  std::vector<Eigen::Isometry3d> group_from_rest_;
  SkinnedMesh link_skin_;  // bones = groups, weights merged per group, vertex_link = labels
  Mesh rest_;
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN("model", BodyModel, mocap::SkinnedMeshModel, "skinned_mesh",
                    "skeleton of 12 links / 27 DOF (10 / 25 without ankles) with a linear-blend "
                    "skinned surface (a MakeHuman-style mesh, or a generated one)",
                    "ankles (true): 1-DOF feet (12 links / 27 DOF); false: 10 links / 25 DOF\n"
                    "chest (false): a 3-DOF spine joint (one link more, the state's last 3 "
                    "coordinates) at the mesh's Spine bone, carrying the head and the arms\n"
                    "mesh (\"\"): skinned mesh file (.obj with skeleton.txt + weights.txt beside "
                    "it, or .dae/.fbx/... via assimp), relative to the current directory; \"\" = "
                    "generate tubes around the skeleton\n"
                    "unit_mm (1000): millimetres per file unit\n"
                    "target_triangles (0): decimate to about this many triangles (0 = keep)\n"
                    "bone_map ({}): {mesh bone: link} overriding the built-in CMU/MakeHuman table\n"
                    "default_pose (\"skeleton\"): or \"mesh\": the mesh's own rest pose\n"
                    "girth (1): the surface broader (> 1) or slimmer about the bones; joints, "
                    "limb lengths and the head stay\n"
                    "segments (16): vertices around each ring of the generated mesh\n"
                    "torso_length, upper_arm_length, ... (mm): override the dimensions fitted to "
                    "the mesh's skeleton")
