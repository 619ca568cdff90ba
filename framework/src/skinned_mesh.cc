#include "mocap/skinned_mesh.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace mocap {
namespace skin_internal {

[[noreturn]] void Fail(const std::string& where, const std::string& what) {
  throw std::runtime_error(where + ": " + what);
}

double SignedVolume(const Mesh& mesh) {
  // Taken about the centroid so that the float rounding of far-from-origin meshes stays small;
  // for a closed mesh the value does not depend on the reference point.
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& v : mesh.vertices) c += v.cast<double>();
  if (!mesh.vertices.empty()) c /= static_cast<double>(mesh.vertices.size());
  double volume = 0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>() - c;
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>() - c;
    const Eigen::Vector3d d = mesh.vertices[t[2]].cast<double>() - c;
    volume += a.dot(b.cross(d));
  }
  return volume / 6.0;
}

// The contour synthesis (render.h) culls back faces for its occlusion z-buffer, so every face
// normal must point outward. Files do not agree on a winding convention, hence a global check:
// the signed volume of an outward-wound closed surface is positive. It is used rather than
// "most normals point away from the centroid", which a body with arms and legs (far from
// star-shaped about its centroid) can fail on inner surfaces; for a nearly closed mesh the
// volume is just as decisive.
void OrientOutward(Mesh* mesh) {
  if (SignedVolume(*mesh) >= 0) return;
  for (Eigen::Vector3i& t : mesh->triangles) std::swap(t[1], t[2]);
}

int DominantBone(const std::vector<std::pair<int, float>>& w) {
  int best = -1;
  float best_w = -1.f;
  for (const auto& [bone, weight] : w) {
    if (weight > best_w) {  // strict: the first of equal weights wins
      best_w = weight;
      best = bone;
    }
  }
  return best;
}

}  // namespace skin_internal

namespace {

using skin_internal::DominantBone;
using skin_internal::Fail;
using skin_internal::OrientOutward;
using skin_internal::SignedVolume;

// ---------------------------------------------------------------------------------------------
// The generated body.

// Cross-sections (skeleton.h's TubeRing; the values follow cone_body's radii) and end caps.
using Ring = TubeRing;
struct Profile {
  std::vector<Ring> rings;  // increasing t
  double cap0, cap1;        // axial extent of the rounded end caps beyond the end rings, mm
};

// The rigid torso's profile cut at `split` (the spine joint's fraction of the torso): the part
// below for the torso link, or the part above for the chest. The cut's cap is a short dome,
// hidden inside the other part.
Profile CutTorsoProfile(const Profile& whole, double split, bool upper) {
  Profile p{CutTubeRings(whole.rings, split, upper), whole.cap0, whole.cap1};
  const Ring& cut = upper ? p.rings.front() : p.rings.back();
  (upper ? p.cap0 : p.cap1) = 0.3 * std::min(cut.rx, cut.ry);
  return p;
}

// The rigid torso's profile, pelvis to neck.
Profile TorsoProfile() {
  return {{{0, 125, 95}, {0.55, 127, 90}, {0.92, 150, 95}, {1, 82, 57}}, 55, 25};
}

Profile LinkProfile(const SkeletonBodyModel& skeleton, int link) {
  const double length = skeleton.LinkLength(link);
  if (skeleton.chest_link() >= 0 && (link == kTorso || link == skeleton.chest_link())) {
    const BodyDimensions& d = skeleton.dimensions();
    return CutTorsoProfile(TorsoProfile(), d.chest_height / d.torso_length, link != kTorso);
  }
  switch (link) {
    case kTorso:
      return TorsoProfile();
    case kHead:  // the top cap ends exactly at the head's length (the top of the head)
      return {{{0, 45, 45}, {0.2, 75, 82}, {0.55, 88, 98}, {0.8, 80, 90}}, 15, 0.2 * length};
    case kLeftUpperArm:
    case kRightUpperArm:
      return {{{0, 50, 50}, {1, 38, 38}}, 40, 30};
    case kLeftLowerArm:
    case kRightLowerArm:
      return {{{0, 38, 38}, {1, 28, 28}}, 30, 25};
    case kLeftUpperLeg:
    case kRightUpperLeg:
      return {{{0, 75, 75}, {1, 52, 52}}, 60, 40};
    case kLeftLowerLeg:
    case kRightLowerLeg:
      return {{{0, 52, 52}, {0.3, 56, 56}, {1, 38, 38}}, 40, 30};
    default:  // feet: flatter than wide; the toe cap ends at the foot's length
      return {{{0, 40, 32}, {0.9, 32, 20}}, 25, 0.1 * length};
  }
}

double SmoothStep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

}  // namespace

int SkinnedMesh::BoneIndex(const std::string& name) const {
  for (size_t i = 0; i < bones.size(); ++i) {
    if (bones[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

// One closed tube per link, swept along the link's axis at the default pose: rings every
// ~30 mm with cone_body's elliptical radii interpolated between a few control sections, and
// quarter-ellipse caps (3 rings and a pole) at both ends so that silhouettes have no corners.
// Tubes overlap at the joints, as cone_body's do; each is closed and wound outward on its own.
//
// Weights: a joint between links P and C (C's frame origin) blends the two within a ball about
// it: a vertex of either tube at distance d from the joint gives the other link the weight
// 0.5 (1 - smoothstep((d - r) / 60 mm)), r the child's radius there, so the share is 1/2 on the
// joint's cross-section and fades smoothly to 0 about 60 mm beyond the surface. A tube's own
// link keeps at least half of the weight (the sum of the others is capped at 1/2), so the
// dominant bone, and with it the vertex label, is always the tube's link.
SkinnedMesh GenerateSkinnedMesh(const SkeletonBodyModel& skeleton, int segments) {
  if (segments < 3) throw std::invalid_argument("GenerateSkinnedMesh: segments must be >= 3");
  constexpr double kRingSpacingMm = 30.0;
  constexpr double kBlendMm = 60.0;
  constexpr int kCapRings = 4;  // quarter ellipse: kCapRings - 1 rings, then the pole
  const auto& links = skeleton.links();
  const int num_links = static_cast<int>(links.size());
  const auto frames = skeleton.ForwardKinematics(skeleton.DefaultPose());

  SkinnedMesh skin;
  for (int l = 0; l < num_links; ++l) {
    SkinBone bone;
    bone.name = links[l].name;
    bone.parent = links[l].parent;
    bone.head = frames[l].translation();
    bone.tail = frames[l] * (skeleton.LinkAxis(l) * skeleton.LinkLength(l));
    skin.bones.push_back(bone);
  }
  // Joint radius of each child link: where its tube meets the parent.
  std::vector<double> joint_radius(num_links, 0);
  for (int l = 0; l < num_links; ++l) {
    const Ring r = LinkProfile(skeleton, l).rings.front();  // a copy: temporary
    joint_radius[l] = std::max(r.rx, r.ry);
  }

  Mesh& mesh = skin.mesh;
  for (int l = 0; l < num_links; ++l) {
    const double len = skeleton.LinkLength(l);
    const Profile profile = LinkProfile(skeleton, l);
    const Eigen::Vector3d axis = skeleton.LinkAxis(l);
    const Eigen::Vector3d u = Eigen::Vector3d::UnitX();
    const Eigen::Vector3d w = axis.cross(u).normalized();
    // Sections: (axial position mm, rx, ry); a zero radius is the pole.
    struct Section {
      double s, rx, ry;
    };
    std::vector<Section> sections;
    const Ring& first = profile.rings.front();
    const Ring& last = profile.rings.back();
    const double s0 = first.t * len, s1 = last.t * len;
    for (int k = 0; k < kCapRings; ++k) {
      const double a = 0.5 * M_PI * k / kCapRings;  // 0 at the pole
      sections.push_back(
          {s0 - profile.cap0 * std::cos(a), first.rx * std::sin(a), first.ry * std::sin(a)});
    }
    const int spans = std::max(1, static_cast<int>(std::ceil((s1 - s0) / kRingSpacingMm)));
    for (int j = 0; j <= spans; ++j) {
      const double t = first.t + (last.t - first.t) * j / spans;
      const Ring r = InterpolateTubeRing(profile.rings, t);
      sections.push_back({t * len, r.rx, r.ry});
    }
    for (int k = kCapRings - 1; k >= 0; --k) {
      const double a = 0.5 * M_PI * k / kCapRings;
      sections.push_back(
          {s1 + profile.cap1 * std::cos(a), last.rx * std::sin(a), last.ry * std::sin(a)});
    }
    // Vertices: pole, rings, pole.
    const int base = static_cast<int>(mesh.vertices.size());
    const int num_rings = static_cast<int>(sections.size()) - 2;
    auto add = [&](const Eigen::Vector3d& local) {
      mesh.vertices.push_back((frames[l] * local).cast<float>());
    };
    add(axis * sections.front().s);
    for (int r = 1; r <= num_rings; ++r) {
      for (int k = 0; k < segments; ++k) {
        const double phi = 2 * M_PI * k / segments;
        add(axis * sections[r].s + u * (sections[r].rx * std::cos(phi)) +
            w * (sections[r].ry * std::sin(phi)));
      }
    }
    add(axis * sections.back().s);
    const int pole0 = base, pole1 = base + 1 + num_rings * segments;
    auto ring_vertex = [&](int r, int k) { return base + 1 + r * segments + (k % segments); };
    const int first_triangle = static_cast<int>(mesh.triangles.size());
    for (int k = 0; k < segments; ++k) {
      mesh.triangles.emplace_back(pole0, ring_vertex(0, k + 1), ring_vertex(0, k));
      for (int r = 0; r + 1 < num_rings; ++r) {
        const int a = ring_vertex(r, k), b = ring_vertex(r, k + 1);
        const int c = ring_vertex(r + 1, k), d = ring_vertex(r + 1, k + 1);
        mesh.triangles.emplace_back(a, b, c);
        mesh.triangles.emplace_back(b, d, c);
      }
      mesh.triangles.emplace_back(pole1, ring_vertex(num_rings - 1, k),
                                  ring_vertex(num_rings - 1, k + 1));
    }
    // The winding above depends on the handedness of (axis, u, w); check it on the closed tube
    // instead of reasoning per link.
    Mesh tube;
    tube.vertices.assign(mesh.vertices.begin() + base, mesh.vertices.end());
    for (size_t t = first_triangle; t < mesh.triangles.size(); ++t) {
      tube.triangles.push_back(mesh.triangles[t] - Eigen::Vector3i::Constant(base));
    }
    if (SignedVolume(tube) < 0) {
      for (size_t t = first_triangle; t < mesh.triangles.size(); ++t) {
        std::swap(mesh.triangles[t][1], mesh.triangles[t][2]);
      }
    }
    // Weights across the joints of this link (its own, and its children's).
    for (int v = base; v < static_cast<int>(mesh.vertices.size()); ++v) {
      const Eigen::Vector3d p = mesh.vertices[v].cast<double>();
      std::vector<std::pair<int, double>> others;
      auto blend = [&](int other, int child) {
        const double d = (p - frames[child].translation()).norm() - joint_radius[child];
        const double share = 0.5 * (1 - SmoothStep(d / kBlendMm));
        if (share > 1e-4) others.emplace_back(other, share);
      };
      if (links[l].parent >= 0) blend(links[l].parent, l);
      for (int c = 0; c < num_links; ++c) {
        if (links[c].parent == l) blend(c, c);
      }
      double sum = 0;
      for (const auto& o : others) sum += o.second;
      const double scale = sum > 0.5 ? 0.5 / sum : 1.0;
      std::vector<std::pair<int, float>> weights = {{l, static_cast<float>(1 - sum * scale)}};
      for (const auto& [other, share] : others) {
        weights.emplace_back(other, static_cast<float>(share * scale));
      }
      skin.weights.push_back(std::move(weights));
      mesh.vertex_link.push_back(l);
    }
  }
  mesh.BuildEdges();
  return skin;
}

// Vertex clustering: every vertex falls into a cubic cell of side h; the vertices of one cell
// and one connected component merge into their mean, with the mean of their weights
// (separate closed parts that overlap, like the generated tubes at the joints, would
// otherwise fuse into non-manifold remains); triangles whose corners merge are
// dropped, and so is a pair of coincident opposite triangles (the collapsed remains of a thin
// part), so the result stays a closed surface where the input was. Surviving triangles keep
// their corner order, hence their outward winding (checked again at the end). The triangle
// count falls with h (not strictly), so h is found by bisection on log h for the count
// nearest the target. Simple and robust rather than optimal: quadric-error edge collapse
// would keep more detail at the same count.
SkinnedMesh Decimate(const SkinnedMesh& in, int target_triangles) {
  if (target_triangles <= 0 || static_cast<int>(in.mesh.triangles.size()) <= target_triangles) {
    return in;
  }
  const int n = static_cast<int>(in.mesh.vertices.size());
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const auto& v : in.mesh.vertices) {
    lo = lo.cwiseMin(v.cast<double>());
    hi = hi.cwiseMax(v.cast<double>());
  }
  const double diagonal = (hi - lo).norm();
  if (!(diagonal > 0)) return in;
  // Connected components (union-find over the triangles' corners).
  std::vector<int> component(n);
  for (int v = 0; v < n; ++v) component[v] = v;
  auto root = [&](int v) {
    while (component[v] != v) v = component[v] = component[component[v]];
    return v;
  };
  for (const Eigen::Vector3i& t : in.mesh.triangles) {
    for (int k = 1; k < 3; ++k) component[root(t[k])] = root(t[0]);
  }
  for (int v = 0; v < n; ++v) component[v] = root(v);

  struct Result {
    std::vector<int> cluster;  // per input vertex
    int num_clusters = 0;
    std::vector<Eigen::Vector3i> triangles;
  };
  auto cluster = [&](double h) {
    Result r;
    r.cluster.resize(n);
    std::map<std::array<int64_t, 4>, int> cells;
    for (int v = 0; v < n; ++v) {
      const Eigen::Vector3d q = (in.mesh.vertices[v].cast<double>() - lo) / h;
      const std::array<int64_t, 4> key = {static_cast<int64_t>(q.x()), static_cast<int64_t>(q.y()),
                                          static_cast<int64_t>(q.z()), component[v]};
      auto [it, inserted] = cells.emplace(key, r.num_clusters);
      if (inserted) ++r.num_clusters;
      r.cluster[v] = it->second;
    }
    // Canonical form: the smallest corner first, orientation kept; `sorted` ignores it.
    std::map<std::array<int, 3>, std::vector<Eigen::Vector3i>> by_corners;
    for (const Eigen::Vector3i& t : in.mesh.triangles) {
      Eigen::Vector3i c(r.cluster[t[0]], r.cluster[t[1]], r.cluster[t[2]]);
      if (c[0] == c[1] || c[1] == c[2] || c[0] == c[2]) continue;
      while (c[0] > c[1] || c[0] > c[2]) c = Eigen::Vector3i(c[1], c[2], c[0]);
      std::array<int, 3> sorted = {c[0], c[1], c[2]};
      std::sort(sorted.begin(), sorted.end());
      by_corners[sorted].push_back(c);
    }
    for (const auto& [corners, list] : by_corners) {
      bool both = false;
      for (const auto& t : list) both |= t != list.front();
      if (!both) r.triangles.push_back(list.front());
    }
    return r;
  };

  // Bisection on log h: small h keeps everything, h = diagonal collapses everything.
  double log_lo = std::log(diagonal * 1e-5), log_hi = std::log(diagonal);
  Result best = cluster(std::exp(log_lo));
  auto off = [&](const Result& r) {
    return std::abs(static_cast<int>(r.triangles.size()) - target_triangles);
  };
  for (int iter = 0; iter < 40; ++iter) {
    const double mid = 0.5 * (log_lo + log_hi);
    Result r = cluster(std::exp(mid));
    const int count = static_cast<int>(r.triangles.size());
    if (off(r) < off(best)) best = r;
    if (count == target_triangles) break;
    if (count > target_triangles) {
      log_lo = mid;
    } else {
      log_hi = mid;
    }
  }

  // Drop clusters no triangle uses, then average positions and weights.
  std::vector<int> used(best.num_clusters, -1);
  int num_out = 0;
  for (const auto& t : best.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (used[t[k]] < 0) used[t[k]] = num_out++;
    }
  }
  SkinnedMesh out;
  out.bones = in.bones;
  std::vector<Eigen::Vector3d> sum(num_out, Eigen::Vector3d::Zero());
  std::vector<int> count(num_out, 0);
  std::vector<std::map<int, double>> weight_sum(num_out);
  for (int v = 0; v < n; ++v) {
    const int c = used[best.cluster[v]];
    if (c < 0) continue;
    sum[c] += in.mesh.vertices[v].cast<double>();
    ++count[c];
    for (const auto& [bone, w] : in.weights[v]) weight_sum[c][bone] += w;
  }
  out.mesh.vertices.resize(num_out);
  out.weights.resize(num_out);
  for (int c = 0; c < num_out; ++c) {
    out.mesh.vertices[c] = (sum[c] / count[c]).cast<float>();
    double total = 0;
    for (const auto& [bone, w] : weight_sum[c]) total += w;
    for (const auto& [bone, w] : weight_sum[c]) {
      out.weights[c].emplace_back(bone, static_cast<float>(w / total));
    }
    std::stable_sort(out.weights[c].begin(), out.weights[c].end(),
                     [](const auto& a, const auto& b) { return a.second > b.second; });
  }
  for (const auto& t : best.triangles) {
    out.mesh.triangles.emplace_back(used[t[0]], used[t[1]], used[t[2]]);
  }
  OrientOutward(&out.mesh);
  out.mesh.vertex_link.resize(num_out);
  for (int c = 0; c < num_out; ++c) out.mesh.vertex_link[c] = DominantBone(out.weights[c]);
  out.mesh.BuildEdges();
  return out;
}

// v' = sum_b w_b M_b v is evaluated as v + sum_b w_b ((R_b - I) v + t_b): equal when the
// weights sum to 1, but identity transforms then add exact zeros, so the rest pose reproduces
// the rest mesh bit for bit (the direct sum would round by up to an ulp of the weight sum).
void SkinVertices(const SkinnedMesh& mesh, const std::vector<Eigen::Isometry3d>& bone_from_rest,
                  Mesh* posed) {
  if (bone_from_rest.size() != mesh.bones.size()) {
    throw std::invalid_argument("SkinVertices: " + std::to_string(bone_from_rest.size()) +
                                " transforms for " + std::to_string(mesh.bones.size()) + " bones");
  }
  if (mesh.weights.size() != mesh.mesh.vertices.size()) {
    throw std::invalid_argument("SkinVertices: weights and vertices differ in number");
  }
  if (posed != &mesh.mesh && (posed->vertices.size() != mesh.mesh.vertices.size() ||
                              posed->triangles.size() != mesh.mesh.triangles.size())) {
    *posed = mesh.mesh;
  }
  const size_t num_bones = bone_from_rest.size();
  std::vector<Eigen::Matrix3d> a(num_bones);
  std::vector<Eigen::Vector3d> t(num_bones);
  for (size_t b = 0; b < num_bones; ++b) {
    a[b] = bone_from_rest[b].linear() - Eigen::Matrix3d::Identity();
    t[b] = bone_from_rest[b].translation();
  }
  for (size_t v = 0; v < mesh.weights.size(); ++v) {
    const Eigen::Vector3d p = mesh.mesh.vertices[v].cast<double>();
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (const auto& [bone, w] : mesh.weights[v]) d += w * (a[bone] * p + t[bone]);
    posed->vertices[v] = (p + d).cast<float>();
  }
}

namespace {

int LinkNamed(const std::vector<std::string>& link_names, const std::string& name) {
  const auto it = std::find(link_names.begin(), link_names.end(), name);
  return it == link_names.end() ? -1 : static_cast<int>(it - link_names.begin());
}

}  // namespace

int BoneLink(const std::string& bone, const std::vector<std::string>& link_names) {
  static const std::map<std::string, std::string> kTable = [] {
    std::map<std::string, std::string> m = {
        {"Hips", "torso"}, {"LowerBack", "torso"}, {"Spine", "chest"}, {"Spine1", "chest"},
        {"Neck", "head"},  {"Neck1", "head"},      {"Head", "head"}};
    for (const std::string side : {"Left", "Right"}) {
      const std::string l = side == "Left" ? "left_" : "right_";
      m[side + "Shoulder"] = "chest";  // the collar bone
      m[side + "Arm"] = l + "upper_arm";
      m[side + "ForeArm"] = l + "lower_arm";
      m[side + "Hand"] = l + "lower_arm";
      m[side + "UpLeg"] = l + "upper_leg";
      m[side + "Leg"] = l + "lower_leg";
      m[side + "Foot"] = l + "foot";
      m[side + "ToeBase"] = l + "foot";
    }
    return m;
  }();
  const auto it = kTable.find(bone);
  const std::string link = it != kTable.end() ? it->second : bone;
  const int index = LinkNamed(link_names, link);
  if (index >= 0) return index;
  for (const std::string side : {"left_", "right_"}) {
    if (link == side + "foot") return LinkNamed(link_names, side + "lower_leg");
  }
  if (link == "chest") return LinkNamed(link_names, "torso");  // a rigid torso
  return -1;
}

void ApplyGirth(double girth, const std::vector<std::string>& link_names, SkinnedMesh* mesh) {
  const int nb = static_cast<int>(mesh->bones.size());
  const std::vector<int> bone_link = BoneLinks(*mesh, link_names);
  std::vector<Eigen::Vector3d> axis(nb, Eigen::Vector3d::Zero());
  std::vector<bool> head(nb, false);
  for (int b = 0; b < nb; ++b) {
    const Eigen::Vector3d d = mesh->bones[b].tail - mesh->bones[b].head;
    if (d.norm() >= 1.0) axis[b] = d.normalized();
    head[b] = bone_link[b] >= 0 && link_names[bone_link[b]] == "head";
  }
  for (size_t v = 0; v < mesh->mesh.vertices.size(); ++v) {
    const Eigen::Vector3d p = mesh->mesh.vertices[v].cast<double>();
    Eigen::Vector3d perp = Eigen::Vector3d::Zero();
    double weight = 0;
    for (const auto& [b, w] : mesh->weights[v]) {
      if (axis[b].isZero()) continue;
      weight += w;
      if (head[b]) continue;  // the head keeps its size (its weight still counts: a smooth neck)
      const Eigen::Vector3d r = p - mesh->bones[b].head;
      perp += w * (r - r.dot(axis[b]) * axis[b]);
    }
    if (weight > 0) mesh->mesh.vertices[v] = (p + (girth - 1.0) * perp / weight).cast<float>();
  }
}

std::vector<int> BoneLinks(const SkinnedMesh& mesh, const std::vector<std::string>& link_names,
                           const std::map<std::string, int>& overrides) {
  const int torso = std::max(0, LinkNamed(link_names, "torso"));
  std::vector<int> links;
  links.reserve(mesh.bones.size());
  for (const SkinBone& bone : mesh.bones) {  // parents first
    int l = -1;
    if (auto o = overrides.find(bone.name); o != overrides.end()) {
      l = o->second;
    } else {
      l = BoneLink(bone.name, link_names);
    }
    if (l < 0) l = bone.parent >= 0 ? links[bone.parent] : torso;
    links.push_back(l);
  }
  return links;
}

bool HeadTop(const std::vector<Eigen::Vector3d>& head_points, const Eigen::Vector3d& neck,
             const Eigen::Vector3d& up, Eigen::Vector3d* axis, double* length) {
  if (head_points.empty()) return false;
  double highest = -std::numeric_limits<double>::infinity();
  for (const auto& p : head_points) highest = std::max(highest, (p - neck).dot(up));
  Eigen::Vector3d cap = Eigen::Vector3d::Zero();
  int count = 0;
  for (const auto& p : head_points) {
    const Eigen::Vector3d d = p - neck;
    if (d.dot(up) >= highest - 15.0) {
      cap += d;
      ++count;
    }
  }
  *axis = (cap / count).normalized();
  *length = 0;
  for (const auto& p : head_points) *length = std::max(*length, (p - neck).dot(*axis));
  return true;
}

}  // namespace mocap
