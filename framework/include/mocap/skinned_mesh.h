// Skinned surface meshes: loading (MakeHuman-style OBJ + skeleton.txt + weights.txt, or any
// skinned format assimp reads, e.g. COLLADA), a generated fallback, and linear blend skinning.
// Everything is converted on load to the framework's world convention: mm, z up, the subject
// facing +y with its right side at +x (skeleton.h).
#pragma once

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "mocap/skeleton.h"
#include "mocap/types.h"

namespace mocap {

struct SkinBone {
  std::string name;            // e.g. "LeftForeArm" (CMU names for the MakeHuman rig)
  int parent = -1;             // index into bones, parents first
  Eigen::Vector3d head, tail;  // rest pose, mm, world convention
};

struct SkinnedMesh {
  Mesh mesh;  // rest pose; vertex_link holds the index of the dominant bone (not a link yet)
  std::vector<SkinBone> bones;
  // Per vertex: (bone index, weight), weights summing to 1.
  std::vector<std::vector<std::pair<int, float>>> weights;

  int BoneIndex(const std::string& name) const;  // -1 if absent
};

// Loads `path`: a .obj with skeleton.txt and weights.txt beside it (the layout of
// shared/data/makehuman-male), or any file assimp loads with bones (.dae, .fbx, ...). `unit_mm`
// scales file units (MakeHuman: metres -> 1000). Files are y-up, facing +z, left side at +x (the
// MakeHuman/COLLADA convention) and converted to the world convention: (x, y, z)_file ->
// unit_mm * (-x, z, y)_world, a proper rotation. Triangles are flipped if needed so that face
// normals point outward; weights are normalised. The OBJ path keeps the file's vertex and bone
// order; the assimp path joins identical vertices (so its order is assimp's) and lists bones in
// depth-first scene order, heads from the inverse offset matrices (tails: see the .cc).
// Errors name the file (and line, for the text formats).
SkinnedMesh LoadSkinnedMesh(const std::string& path, double unit_mm = 1000.0);

// A smooth closed surface swept around the bones of `skeleton` at its default pose, with
// smooth skinning weights across each joint; one bone per link (same index, named after it).
// Needs no data files (the default when ../shared is absent).
SkinnedMesh GenerateSkinnedMesh(const SkeletonBodyModel& skeleton, int segments = 16);

// Vertex-clustering decimation to about `target_triangles` (grid cell size found by bisection),
// keeping weights (averaged over merged vertices), outward winding, and rebuilding edges.
// Returns the mesh unchanged when it has no more than `target_triangles` (or target <= 0).
SkinnedMesh Decimate(const SkinnedMesh& mesh, int target_triangles);

// The tracking link of a mesh bone, the one rule for the skinned_mesh plugin and the mocap
// synthesizer (README "Body models"). The built-in table covers the CMU names that the MakeHuman
// "CMU compliant" rig uses (and CMU BVH files):
//   Hips, LowerBack                          -> torso
//   Spine, Spine1                            -> chest (the skeleton's optional spine joint sits
//                                               at Spine's head), or torso without a chest
//   LeftShoulder / RightShoulder (collars)   -> chest, or torso
//   Neck, Neck1, Head                        -> head
//   LeftArm                                  -> left_upper_arm
//   LeftForeArm, LeftHand                    -> left_lower_arm (no wrist DOF: the hand rides on
//                                               the forearm; fingers and thumb inherit it)
//   LeftUpLeg                                -> left_upper_leg
//   LeftLeg                                  -> left_lower_leg
//   LeftFoot, LeftToeBase                    -> left_foot
//   and the same for Right.
// A bone named like a link maps to it (the generated mesh). A foot (by the table or named
// left_foot / right_foot) goes to the lower leg of its side when `link_names` has no foot
// (a model without ankles). Returns the index into `link_names`, or -1 for a bone the rule does
// not cover (LHipJoint, LThumb, LeftFingerBase, LeftHandFinger1, ...: see BoneLinks).
int BoneLink(const std::string& bone, const std::vector<std::string>& link_names);

// Every bone's link (parents first, as SkinnedMesh::bones): `overrides` (bone name -> link index,
// the plugin's bone_map) first, then BoneLink; a bone neither covers inherits its parent's link,
// a root bone goes to the torso (link "torso", else 0).
std::vector<int> BoneLinks(const SkinnedMesh& mesh, const std::vector<std::string>& link_names,
                           const std::map<std::string, int>& overrides = {});

// The body made broader or slimmer, one rule for the mocap synthesizer's rendered subject
// (synth mesh.girth) and the skinned_mesh plugin's tracking model (option girth). Scales every
// vertex's distance from the axes of its bones by `girth`, along the skinning:
//   v' = v + (girth - 1) * sum_b w_b * perp_b(v),
// perp_b(v) the component of v - head_b perpendicular to bone b's axis (head -> tail; bones
// shorter than 1 mm are skipped and their weight renormalised away), zero for the bones of the
// tracking link "head" (BoneLinks of `link_names`): the head keeps its size, so the ground
// truth's top of the head (the rendered head's, HeadTop) and the fitted head length stay.
// Positions along the bones are kept, so the joints and the limb lengths stay where they are;
// the blend keeps the surface continuous across joints. The bones are unchanged.
void ApplyGirth(double girth, const std::vector<std::string>& link_names, SkinnedMesh* mesh);

// The top of a head, the one rule for the skinned_mesh plugin (the fitted head length) and the
// mocap synthesizer (the ground-truth headDistal): the head axis runs from `neck` to the mean of
// the head's points within 15 mm of the highest along `up` (unit), its length is the farthest
// extent of the points along that axis. The top is neck + *length * *axis. False (outputs
// untouched) when `head_points` is empty.
bool HeadTop(const std::vector<Eigen::Vector3d>& head_points, const Eigen::Vector3d& neck,
             const Eigen::Vector3d& up, Eigen::Vector3d* axis, double* length);

// Linear blend skinning: v' = sum_b w_b M_b v, with M_b the transform from the rest pose to
// the posed bone b (world frame, mm), one per bone. Writes positions into `posed`; when its
// vertex or triangle count differs, `posed` is first set to mesh.mesh (topology, edges and
// vertex_link), otherwise its topology and vertex_link are kept (callers relabel vertices).
// Identity transforms reproduce the rest vertices exactly. Thread-safe for distinct `posed`.
void SkinVertices(const SkinnedMesh& mesh, const std::vector<Eigen::Isometry3d>& bone_from_rest,
                  Mesh* posed);

}  // namespace mocap
