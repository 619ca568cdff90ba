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

#include "mocap/skinned_mesh.h"
#include "skinned_mesh_internal.h"

// Loading skinned meshes: MakeHuman's OBJ + skeleton.txt + weights.txt, and any skinned format
// assimp reads. The generated mesh, decimation and skinning are in skinned_mesh.cc.
namespace mocap {
namespace {

namespace fs = std::filesystem;
using skin_internal::DominantBone;
using skin_internal::Fail;
using skin_internal::OrientOutward;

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
}  // namespace

SkinnedMesh LoadSkinnedMesh(const std::string& path, double unit_mm) {
  if (!(unit_mm > 0) || !std::isfinite(unit_mm)) Fail(path, "unit_mm must be > 0");
  if (!fs::exists(path)) Fail(path, "cannot read (no such file)");
  if (Lower(fs::path(path).extension().string()) == ".obj") return LoadObjSkin(path, unit_mm);
  return LoadAssimpSkin(path, unit_mm);
}

}  // namespace mocap
