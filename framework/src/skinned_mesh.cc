#include "mocap/skinned_mesh.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <array>
#include <assimp/Importer.hpp>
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
namespace {

namespace fs = std::filesystem;

[[noreturn]] void Fail(const std::string& where, const std::string& what) {
  throw std::runtime_error(where + ": " + what);
}

// File convention (MakeHuman, COLLADA's default Y_UP): y up, the subject facing +z, its left
// side at +x. World: z up, facing +y, right side at +x. So (x, y, z)_file -> (-x, z, y)_world:
// the matrix [-1 0 0; 0 0 1; 0 1 0] has determinant +1 (a half turn about (0, 1, 1)), so it
// is a rotation and triangle windings keep their outward/inward sense.
Eigen::Vector3d FileToWorld(const Eigen::Vector3d& p, double unit_mm) {
  return unit_mm * Eigen::Vector3d(-p.x(), p.z(), p.y());
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Strips a '#' comment and reports whether anything but blanks is left.
bool StripComment(std::string* line) {
  const size_t hash = line->find('#');
  if (hash != std::string::npos) line->resize(hash);
  return line->find_first_not_of(" \t\r\n") != std::string::npos;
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

double DistanceToSegment(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                         const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

// Common last steps of every loader: merges repeated bones of a vertex, drops non-positive
// weights and normalises to 1 (in double, before rounding to float); vertices left without
// any weight follow the nearest bone segment (a file with a few unweighted vertices, e.g.
// eyes, still loads); orients the triangles outward; sets vertex_link to the dominant bone and
// builds the edges.
void FinishSkinnedMesh(const std::string& source, SkinnedMesh* skin) {
  if (skin->bones.empty()) Fail(source, "no bones");
  if (skin->mesh.vertices.empty() || skin->mesh.triangles.empty()) Fail(source, "no triangles");
  const int num_bones = static_cast<int>(skin->bones.size());
  skin->weights.resize(skin->mesh.vertices.size());
  for (size_t v = 0; v < skin->weights.size(); ++v) {
    std::map<int, double> merged;
    for (const auto& [bone, weight] : skin->weights[v]) {
      if (bone < 0 || bone >= num_bones) Fail(source, "vertex " + std::to_string(v) + ": bad bone");
      if (weight > 0) merged[bone] += weight;
    }
    double sum = 0;
    for (const auto& [bone, weight] : merged) sum += weight;
    std::vector<std::pair<int, float>> out;
    if (sum > 0) {
      for (const auto& [bone, weight] : merged) {
        out.emplace_back(bone, static_cast<float>(weight / sum));
      }
      // Largest first: the dominant bone leads, and the skinning sum adds small terms last.
      std::stable_sort(out.begin(), out.end(),
                       [](const auto& a, const auto& b) { return a.second > b.second; });
    } else {
      const Eigen::Vector3d p = skin->mesh.vertices[v].cast<double>();
      int nearest = 0;
      double best = std::numeric_limits<double>::infinity();
      for (int b = 0; b < num_bones; ++b) {
        const double d = DistanceToSegment(p, skin->bones[b].head, skin->bones[b].tail);
        if (d < best) {
          best = d;
          nearest = b;
        }
      }
      out.emplace_back(nearest, 1.f);
    }
    skin->weights[v] = std::move(out);
  }
  OrientOutward(&skin->mesh);
  skin->mesh.vertex_link.resize(skin->mesh.vertices.size());
  for (size_t v = 0; v < skin->weights.size(); ++v) {
    skin->mesh.vertex_link[v] = DominantBone(skin->weights[v]);
  }
  skin->mesh.BuildEdges();
}

// ---------------------------------------------------------------------------------------------
// OBJ + skeleton.txt + weights.txt (the layout of shared/data/makehuman-male).

void ReadObj(const std::string& path, double unit_mm, Mesh* mesh) {
  std::ifstream in(path);
  if (!in) Fail(path, "cannot read");
  std::string line;
  int line_no = 0;
  std::vector<std::array<int, 2>> face_lines;  // (first triangle, line) for range errors
  while (std::getline(in, line)) {
    ++line_no;
    if (!StripComment(&line)) continue;
    std::istringstream s(line);
    std::string tag;
    s >> tag;
    const std::string where = path + ":" + std::to_string(line_no);
    if (tag == "v") {
      Eigen::Vector3d p;
      if (!(s >> p.x() >> p.y() >> p.z())) Fail(where, "expected 'v x y z'");
      mesh->vertices.push_back(FileToWorld(p, unit_mm).cast<float>());
    } else if (tag == "f") {
      // "f a b c ...", each corner "v", "v/vt", "v//vn" or "v/vt/vn"; only v is used.
      // Negative indices count back from the last vertex read so far (OBJ spec).
      std::vector<int> corners;
      std::string token;
      while (s >> token) {
        const std::string index = token.substr(0, token.find('/'));
        char* end = nullptr;
        const long k = std::strtol(index.c_str(), &end, 10);
        if (index.empty() || *end != '\0' || k == 0) Fail(where, "bad face corner '" + token + "'");
        corners.push_back(k > 0 ? static_cast<int>(k - 1)
                                : static_cast<int>(mesh->vertices.size()) + static_cast<int>(k));
      }
      if (corners.size() < 3) Fail(where, "a face needs at least 3 corners");
      // Polygons become a fan: exact for the convex quads/n-gons body meshes are made of.
      face_lines.push_back({static_cast<int>(mesh->triangles.size()), line_no});
      for (size_t k = 1; k + 1 < corners.size(); ++k) {
        mesh->triangles.emplace_back(corners[0], corners[k], corners[k + 1]);
      }
    }
    // vt, vn, o, g, s, usemtl, mtllib, l, ...: not needed for a skinned silhouette.
  }
  const int n = static_cast<int>(mesh->vertices.size());
  for (size_t i = 0; i < face_lines.size(); ++i) {
    const int first = face_lines[i][0];
    const int last =
        i + 1 < face_lines.size() ? face_lines[i + 1][0] : static_cast<int>(mesh->triangles.size());
    for (int t = first; t < last; ++t) {
      for (int k = 0; k < 3; ++k) {
        if (mesh->triangles[t][k] < 0 || mesh->triangles[t][k] >= n) {
          Fail(path + ":" + std::to_string(face_lines[i][1]),
               "face refers to a vertex outside 1.." + std::to_string(n));
        }
      }
    }
  }
}

// `bone parent head_x head_y head_z tail_x tail_y tail_z`, parent "-" for the root, parents
// before their children.
std::vector<SkinBone> ReadSkeletonTxt(const std::string& path, double unit_mm) {
  std::ifstream in(path);
  if (!in) Fail(path, "cannot read (an OBJ needs skeleton.txt and weights.txt beside it)");
  std::vector<SkinBone> bones;
  std::map<std::string, int> index;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!StripComment(&line)) continue;
    const std::string where = path + ":" + std::to_string(line_no);
    std::istringstream s(line);
    SkinBone bone;
    std::string parent;
    Eigen::Vector3d head, tail;
    if (!(s >> bone.name >> parent >> head.x() >> head.y() >> head.z() >> tail.x() >> tail.y() >>
          tail.z())) {
      Fail(where, "expected 'bone parent head_x head_y head_z tail_x tail_y tail_z'");
    }
    if (index.count(bone.name)) Fail(where, "bone '" + bone.name + "' defined twice");
    if (parent != "-") {
      auto it = index.find(parent);
      if (it == index.end()) Fail(where, "parent '" + parent + "' is not defined before");
      bone.parent = it->second;
    }
    bone.head = FileToWorld(head, unit_mm);
    bone.tail = FileToWorld(tail, unit_mm);
    index[bone.name] = static_cast<int>(bones.size());
    bones.push_back(bone);
  }
  if (bones.empty()) Fail(path, "no bones");
  return bones;
}

// `vertex_index(0-based) count (bone weight)*`.
void ReadWeightsTxt(const std::string& path, SkinnedMesh* skin) {
  std::ifstream in(path);
  if (!in) Fail(path, "cannot read (an OBJ needs skeleton.txt and weights.txt beside it)");
  skin->weights.assign(skin->mesh.vertices.size(), {});
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!StripComment(&line)) continue;
    const std::string where = path + ":" + std::to_string(line_no);
    std::istringstream s(line);
    long vertex = -1;
    int count = -1;
    if (!(s >> vertex >> count) || count < 0) Fail(where, "expected 'vertex count (bone weight)*'");
    if (vertex < 0 || vertex >= static_cast<long>(skin->weights.size())) {
      Fail(where, "vertex " + std::to_string(vertex) + " outside the mesh's " +
                      std::to_string(skin->weights.size()) + " vertices");
    }
    for (int k = 0; k < count; ++k) {
      std::string bone;
      double weight;
      if (!(s >> bone >> weight)) {
        Fail(where, "expected " + std::to_string(count) + " (bone weight)");
      }
      const int b = skin->BoneIndex(bone);
      if (b < 0) Fail(where, "unknown bone '" + bone + "'");
      skin->weights[vertex].emplace_back(b, static_cast<float>(weight));
    }
  }
}

SkinnedMesh LoadObjSkin(const std::string& path, double unit_mm) {
  SkinnedMesh skin;
  ReadObj(path, unit_mm, &skin.mesh);
  const fs::path dir = fs::path(path).parent_path();
  skin.bones = ReadSkeletonTxt((dir / "skeleton.txt").string(), unit_mm);
  ReadWeightsTxt((dir / "weights.txt").string(), &skin);
  FinishSkinnedMesh(path, &skin);
  return skin;
}

// ---------------------------------------------------------------------------------------------
// Any skinned format assimp reads.

Eigen::Matrix4d ToEigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d out;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) out(r, c) = m[r][c];
  }
  return out;
}

// Bones come from aiMesh::mBones (their offset matrix maps mesh space to the bone's frame at
// bind time), the hierarchy from the scene nodes of the same names: a bone's parent is its
// nearest ancestor node that is a bone; bones are listed in depth-first node order (parents
// first). Heads are the origins of the inverse offset matrices, taken through the global
// transform of the mesh's node (so the file's unit and up-axis handling by assimp applies).
// The formats store no tails: a bone's tail is the head of the child most in line with the
// bone's incoming direction (parent head -> head), i.e. the chain's continuation (Spine1 ->
// Neck, not the collar bones; LeftHand -> LeftFingerBase, not the thumb), for a root the
// farthest child's head (Hips -> LowerBack; LHipJoint starts at the Hips' head); a leaf's tail
// continues the
// parent-to-head direction (or, when that is degenerate, the bone's own y axis, the
// Blender/MakeHuman convention) up to the farthest vertex the bone dominates, or half the
// parent's length when it dominates none. Formats that drop bones without weights (COLLADA
// through assimp does) simply have fewer bones; skinning does not need them.
SkinnedMesh LoadAssimpSkin(const std::string& path, double unit_mm) {
  Assimp::Importer importer;
  const aiScene* scene =
      importer.ReadFile(path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices);
  if (scene == nullptr || scene->mRootNode == nullptr) {
    Fail(path, std::string("assimp cannot load it: ") + importer.GetErrorString());
  }
  // Global transforms, and the first node showing each mesh.
  std::unordered_map<const aiNode*, Eigen::Matrix4d> global;
  std::map<std::string, const aiNode*> node_by_name;
  std::vector<const aiNode*> mesh_node(scene->mNumMeshes, nullptr);
  std::vector<const aiNode*> dfs_order;
  std::vector<std::pair<const aiNode*, Eigen::Matrix4d>> stack = {
      {scene->mRootNode, Eigen::Matrix4d::Identity()}};
  while (!stack.empty()) {
    auto [node, parent_global] = stack.back();
    stack.pop_back();
    const Eigen::Matrix4d g = parent_global * ToEigen(node->mTransformation);
    global[node] = g;
    dfs_order.push_back(node);
    node_by_name.emplace(node->mName.C_Str(), node);
    for (unsigned i = 0; i < node->mNumMeshes; ++i) {
      if (node->mMeshes[i] < scene->mNumMeshes && mesh_node[node->mMeshes[i]] == nullptr) {
        mesh_node[node->mMeshes[i]] = node;
      }
    }
    // Reverse push keeps the file's child order in the depth-first listing.
    for (unsigned i = node->mNumChildren; i-- > 0;) stack.emplace_back(node->mChildren[i], g);
  }

  // Bone heads and axes (world), from the first mesh that names each bone.
  struct BoneBind {
    Eigen::Vector3d head, axis;
  };
  std::map<std::string, BoneBind> binds;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    const Eigen::Matrix4d g = mesh_node[m] ? global[mesh_node[m]] : Eigen::Matrix4d::Identity();
    for (unsigned b = 0; b < mesh->mNumBones; ++b) {
      const aiBone* bone = mesh->mBones[b];
      if (binds.count(bone->mName.C_Str())) continue;
      const Eigen::Matrix4d bind = g * ToEigen(bone->mOffsetMatrix).inverse();
      BoneBind bb;
      bb.head = FileToWorld(bind.block<3, 1>(0, 3), unit_mm);
      bb.axis = FileToWorld(bind.block<3, 1>(0, 1), 1.0).normalized();
      binds[bone->mName.C_Str()] = bb;
    }
  }
  if (binds.empty()) Fail(path, "no bones (not a skinned mesh)");

  SkinnedMesh skin;
  std::map<std::string, int> index;
  std::unordered_map<const aiNode*, int> node_bone;
  for (const aiNode* node : dfs_order) {
    auto it = binds.find(node->mName.C_Str());
    if (it == binds.end() || index.count(it->first)) continue;
    SkinBone bone;
    bone.name = it->first;
    for (const aiNode* p = node->mParent; p != nullptr; p = p->mParent) {
      auto pb = node_bone.find(p);
      if (pb != node_bone.end()) {
        bone.parent = pb->second;
        break;
      }
    }
    bone.head = it->second.head;
    node_bone[node] = static_cast<int>(skin.bones.size());
    index[bone.name] = static_cast<int>(skin.bones.size());
    skin.bones.push_back(bone);
  }
  for (const auto& [name, bind] : binds) {  // bones without a node: roots
    if (index.count(name)) continue;
    SkinBone bone;
    bone.name = name;
    bone.head = bind.head;
    index[name] = static_cast<int>(skin.bones.size());
    skin.bones.push_back(bone);
  }

  // Geometry of every mesh; a mesh without bones rides rigidly on the bone of its node.
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    const Eigen::Matrix4d g = mesh_node[m] ? global[mesh_node[m]] : Eigen::Matrix4d::Identity();
    const int base = static_cast<int>(skin.mesh.vertices.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D& p = mesh->mVertices[v];
      const Eigen::Vector3d q = (g * Eigen::Vector4d(p.x, p.y, p.z, 1.0)).head<3>();
      skin.mesh.vertices.push_back(FileToWorld(q, unit_mm).cast<float>());
    }
    skin.weights.resize(skin.mesh.vertices.size());
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines survive triangulation
      skin.mesh.triangles.emplace_back(base + static_cast<int>(face.mIndices[0]),
                                       base + static_cast<int>(face.mIndices[1]),
                                       base + static_cast<int>(face.mIndices[2]));
    }
    if (mesh->mNumBones > 0) {
      for (unsigned b = 0; b < mesh->mNumBones; ++b) {
        const aiBone* bone = mesh->mBones[b];
        const int bi = index.at(bone->mName.C_Str());
        for (unsigned k = 0; k < bone->mNumWeights; ++k) {
          const aiVertexWeight& w = bone->mWeights[k];
          if (w.mVertexId >= mesh->mNumVertices) Fail(path, "bone weight outside its mesh");
          skin.weights[base + static_cast<int>(w.mVertexId)].emplace_back(bi, w.mWeight);
        }
      }
    } else {
      int bi = 0;
      for (const aiNode* p = mesh_node[m]; p != nullptr; p = p->mParent) {
        auto pb = node_bone.find(p);
        if (pb != node_bone.end()) {
          bi = pb->second;
          break;
        }
      }
      for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
        skin.weights[base + v].emplace_back(bi, 1.f);
      }
    }
  }

  // Tails (see above). Dominant bones first, from the raw weights.
  const int num_bones = static_cast<int>(skin.bones.size());
  std::vector<std::vector<int>> children(num_bones);
  for (int b = 0; b < num_bones; ++b) {
    if (skin.bones[b].parent >= 0) children[skin.bones[b].parent].push_back(b);
  }
  std::vector<int> dominant(skin.mesh.vertices.size(), -1);
  for (size_t v = 0; v < dominant.size(); ++v) dominant[v] = DominantBone(skin.weights[v]);
  constexpr double kMinLengthMm = 1e-3;
  for (int b = 0; b < num_bones; ++b) {  // parents first: a leaf may use its parent's tail
    SkinBone& bone = skin.bones[b];
    Eigen::Vector3d incoming = Eigen::Vector3d::Zero();
    if (bone.parent >= 0) incoming = bone.head - skin.bones[bone.parent].head;
    const bool has_incoming = incoming.norm() > kMinLengthMm;
    double best = -std::numeric_limits<double>::infinity();
    for (int c : children[b]) {
      const Eigen::Vector3d d = skin.bones[c].head - bone.head;
      if (d.norm() <= kMinLengthMm) continue;
      const double score = has_incoming ? d.normalized().dot(incoming.normalized()) : d.norm();
      if (score > best) {
        best = score;
        bone.tail = skin.bones[c].head;
      }
    }
    if (best > -std::numeric_limits<double>::infinity()) continue;
    Eigen::Vector3d dir = binds.at(bone.name).axis;
    double parent_length = 0;
    if (bone.parent >= 0) {
      const SkinBone& parent = skin.bones[bone.parent];
      parent_length = (parent.tail - parent.head).norm();
      if ((bone.head - parent.head).norm() > kMinLengthMm) {
        dir = (bone.head - parent.head).normalized();
      }
    }
    double extent = 0;
    for (size_t v = 0; v < dominant.size(); ++v) {
      if (dominant[v] == b) {
        extent = std::max(extent, (skin.mesh.vertices[v].cast<double>() - bone.head).dot(dir));
      }
    }
    if (!(extent > kMinLengthMm)) extent = parent_length > 0 ? 0.5 * parent_length : 0.05 * unit_mm;
    bone.tail = bone.head + extent * dir;
  }
  FinishSkinnedMesh(path, &skin);
  return skin;
}

// ---------------------------------------------------------------------------------------------
// The generated body.

// Cross-section at a fraction t of the link's length: half-widths along the link's lateral
// axis (x) and its frontal one (the remaining axis), mm. The values follow cone_body's radii.
struct Ring {
  double t, rx, ry;
};
struct Profile {
  std::vector<Ring> rings;  // increasing t
  double cap0, cap1;        // axial extent of the rounded end caps beyond the end rings, mm
};

Profile LinkProfile(int link, double length) {
  switch (link) {
    case kTorso:
      return {{{0, 125, 95}, {0.55, 127, 90}, {0.92, 150, 95}, {1, 82, 57}}, 55, 25};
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

Ring InterpolateRing(const std::vector<Ring>& rings, double t) {
  if (t <= rings.front().t) return rings.front();
  for (size_t k = 1; k < rings.size(); ++k) {
    if (t <= rings[k].t) {
      const double s = (t - rings[k - 1].t) / (rings[k].t - rings[k - 1].t);
      return {t, rings[k - 1].rx + s * (rings[k].rx - rings[k - 1].rx),
              rings[k - 1].ry + s * (rings[k].ry - rings[k - 1].ry)};
    }
  }
  return rings.back();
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

SkinnedMesh LoadSkinnedMesh(const std::string& path, double unit_mm) {
  if (!(unit_mm > 0) || !std::isfinite(unit_mm)) Fail(path, "unit_mm must be > 0");
  if (!fs::exists(path)) Fail(path, "cannot read (no such file)");
  if (Lower(fs::path(path).extension().string()) == ".obj") return LoadObjSkin(path, unit_mm);
  return LoadAssimpSkin(path, unit_mm);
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
    const Ring r = LinkProfile(l, skeleton.LinkLength(l)).rings.front();  // a copy: temporary
    joint_radius[l] = std::max(r.rx, r.ry);
  }

  Mesh& mesh = skin.mesh;
  for (int l = 0; l < num_links; ++l) {
    const double len = skeleton.LinkLength(l);
    const Profile profile = LinkProfile(l, len);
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
      const Ring r = InterpolateRing(profile.rings, t);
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
        {"Hips", "torso"}, {"LowerBack", "torso"}, {"Spine", "torso"}, {"Spine1", "torso"},
        {"Neck", "head"},  {"Neck1", "head"},      {"Head", "head"}};
    for (const std::string side : {"Left", "Right"}) {
      const std::string l = side == "Left" ? "left_" : "right_";
      m[side + "Shoulder"] = "torso";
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
  return -1;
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
