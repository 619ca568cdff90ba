#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "mocap/bvh.h"
#include "mocap/ik.h"
#include "mocap/skinned_mesh.h"
#include "synth_internal.h"

namespace mocap::synth_internal {

namespace {

// ---- Real motion capture: a BVH clip drives a skinned mesh -----------------------------------

// Mesh bone -> clip joint. The MakeHuman rig uses CMU names; the Boxing_Toes clip has its own.
std::map<std::string, std::string> DefaultJointMap(const SkinnedMesh& mesh, const BvhClip& clip) {
  const bool cmu_clip = clip.JointIndex("LeftUpLeg") >= 0;
  static const std::map<std::string, std::string> kToBoxing = {{"Hips", "Hips"},
                                                               {"LowerBack", "Ab"},
                                                               {"Spine1", "Chest"},
                                                               {"Neck", "Neck"},
                                                               {"Head", "Head"},
                                                               {"LeftShoulder", "LeftCollar"},
                                                               {"LeftArm", "LeftShoulder"},
                                                               {"LeftForeArm", "LeftElbow"},
                                                               {"LeftHand", "LeftWrist"},
                                                               {"RightShoulder", "RightCollar"},
                                                               {"RightArm", "RightShoulder"},
                                                               {"RightForeArm", "RightElbow"},
                                                               {"RightHand", "RightWrist"},
                                                               {"LeftUpLeg", "LeftHip"},
                                                               {"LeftLeg", "LeftKnee"},
                                                               {"LeftFoot", "LeftAnkle"},
                                                               {"LeftToeBase", "LeftToes"},
                                                               {"RightUpLeg", "RightHip"},
                                                               {"RightLeg", "RightKnee"},
                                                               {"RightFoot", "RightAnkle"},
                                                               {"RightToeBase", "RightToes"}};
  // Generated meshes: bones named after the links.
  static const std::map<std::string, std::string> kLinksToCmu = {
      {"torso", "Hips"},
      {"head", "Head"},
      {"left_upper_arm", "LeftArm"},
      {"left_lower_arm", "LeftForeArm"},
      {"right_upper_arm", "RightArm"},
      {"right_lower_arm", "RightForeArm"},
      {"left_upper_leg", "LeftUpLeg"},
      {"left_lower_leg", "LeftLeg"},
      {"right_upper_leg", "RightUpLeg"},
      {"right_lower_leg", "RightLeg"},
      {"left_foot", "LeftFoot"},
      {"right_foot", "RightFoot"}};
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

}  // namespace

// Playing at `speed` is resampling to fps / speed: clip frames first + k * speed * clip_fps / fps,
// fractional ones slerped by BvhGlobalTransforms.
std::vector<double> ClipFrames(const BvhClip& clip, const SynthOptions& options) {
  const nlohmann::json& mo = options.mocap;
  const std::string file = mo.at("file").get<std::string>();
  const int first = mo.value("first_frame", 0);
  const double speed = mo.value("speed", 1.0);
  if (!(speed > 0) || !std::isfinite(speed))
    throw std::invalid_argument("synth: mocap.speed must be positive");
  std::vector<double> clip_frames;
  const std::string at_speed = speed == 1.0 ? "" : " at speed " + std::to_string(speed);
  try {
    clip_frames = ResampleFrames(clip, first, options.frames, options.fps / speed);
  } catch (const std::exception& e) {
    throw std::runtime_error(file + ": " + e.what() + at_speed);
  }
  if (clip_frames.empty() || clip_frames.back() > static_cast<double>(clip.frames.size() - 1)) {
    throw std::runtime_error(file + ": " + std::to_string(clip.frames.size()) + " frames at " +
                             std::to_string(clip.fps()) + " Hz cannot give " +
                             std::to_string(options.frames) + " frames at " +
                             std::to_string(options.fps) + " Hz from frame " +
                             std::to_string(first) + at_speed);
  }
  return clip_frames;
}

Mesh MocapRestMesh(const SkinnedMesh& mesh, const std::vector<std::string>& link_names) {
  const std::vector<int> bone_link = BoneLinks(mesh, link_names);
  Mesh rest = mesh.mesh;
  for (int& l : rest.vertex_link) l = bone_link[l];
  return rest;
}

// Builds the per-bone skinning transforms of every frame: bone b follows its clip joint j,
//   M_b(t) = T(p_j(t)) * R_j(t) R_j(rest)^-1 * Q_b * T(-head_b),
// where Q_b turns the mesh's rest bone direction (A-pose) onto the clip's rest direction (the
// T-pose of zero channels): the rest-pose correction. Unmapped bones follow their parent.
void SynthesizeMocap(const BodyModel& model, const SynthOptions& options,
                     const std::string& out_dir,
                     const std::function<void(int done, int total)>& progress, Scene& scene,
                     const std::vector<std::string>& link_names) {
  const nlohmann::json& mo = options.mocap;
  const std::string file = mo.at("file").get<std::string>();
  const BvhClip clip = ReadBvh(file);
  BvhFrameConvention conv;
  conv.unit_mm = mo.value("unit_mm", 1.0);
  const std::vector<double> clip_frames = ClipFrames(clip, options);
  // The surface.
  BodyDimensions generic;
  generic.ankles = true;
  const KinematicSkeleton generic_skeleton(generic);
  const std::string mesh_file = options.mesh.is_object() ? options.mesh.value("file", "") : "";
  SkinnedMesh mesh = mesh_file.empty()
                         ? GenerateSkinnedMesh(generic_skeleton)
                         : LoadSkinnedMesh(mesh_file, options.mesh.value("unit_mm", 1000.0));
  const double girth = options.mesh.is_object() ? options.mesh.value("girth", 1.0) : 1.0;
  if (!(girth > 0) || !std::isfinite(girth))
    throw std::invalid_argument("synth: mesh.girth must be positive");
  if (girth != 1.0) mocap::ApplyGirth(girth, link_names, &mesh);
  std::map<std::string, std::string> joint_map = DefaultJointMap(mesh, clip);
  if (mo.contains("joint_map")) {
    for (auto it = mo["joint_map"].begin(); it != mo["joint_map"].end(); ++it) {
      if (mesh.BoneIndex(it.key()) < 0)
        throw std::runtime_error("mocap.joint_map: the mesh has no bone " + it.key());
      if (clip.JointIndex(it.value()) < 0)
        throw std::runtime_error("mocap.joint_map: " + file + " has no joint " +
                                 it.value().get<std::string>());
      joint_map[it.key()] = it.value();
    }
  }
  const int nb = static_cast<int>(mesh.bones.size());
  std::vector<int> bone_joint(nb, -1);
  for (int b = 0; b < nb; ++b) {
    if (auto it = joint_map.find(mesh.bones[b].name); it != joint_map.end())
      bone_joint[b] = clip.JointIndex(it->second);
  }
  // The clip's rest pose: every channel zero.
  BvhClip rest_clip = clip;
  rest_clip.frames.assign(1, std::vector<double>(clip.frames[0].size(), 0.0));
  const std::vector<Eigen::Isometry3d> rest = BvhGlobalTransforms(rest_clip, 0, conv);
  // A bone's direction partner: the clip joint of its first mapped child bone.
  auto child_joint = [&](int b) {
    for (int c = 0; c < nb; ++c) {
      if (mesh.bones[c].parent == b && bone_joint[c] >= 0 && bone_joint[c] != bone_joint[b])
        return bone_joint[c];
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
  if (ratios.size() < 4)
    throw std::runtime_error(file + ": fewer than 4 mesh bones map onto clip joints");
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
      correction[b] = Eigen::Quaterniond::FromTwoVectors(
          mesh.bones[b].tail - mesh.bones[b].head, rest[c].translation() - rest[j].translation());
    } else if (mesh.bones[b].parent >= 0) {
      correction[b] = correction[mesh.bones[b].parent];
    }
  }
  // Ground truth: the clip's own joints, centred on the origin (the cameras look there) with the
  // lowest ankle of the sequence at 70 mm.
  EndpointJointMap endpoint_map = DefaultEndpointMap(clip);
  if (mo.contains("endpoint_map")) {
    for (auto it = mo["endpoint_map"].begin(); it != mo["endpoint_map"].end(); ++it)
      endpoint_map[it.key()] = it.value();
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
    lowest = std::min(
        {lowest, endpoints[f](2, kLeftLowerLegDistal), endpoints[f](2, kRightLowerLegDistal)});
  }
  const Eigen::Vector3d shift(-centre.x(), -centre.y(), 70.0 - lowest);
  for (int f = 0; f < nf; ++f) {
    endpoints[f].colwise() += shift;
    for (auto& g : globals[f]) g.pretranslate(shift);
  }
  // Labels and look: each vertex's dominant bone -> its tracking link.
  const Mesh rest_mesh = MocapRestMesh(mesh, link_names);
  scene.look = MakeBodyLook(
      rest_mesh, link_names,
      std::vector<Eigen::Isometry3d>(link_names.size(), Eigen::Isometry3d::Identity()), options);
  scene.vignette = MakeVignette(options.width, options.height);
  auto pose = [&](int f, Mesh* posed) {
    std::vector<Eigen::Isometry3d> m(nb);
    for (int b = 0; b < nb; ++b) {
      const int j = bone_joint[b];
      if (j < 0) {
        m[b] = mesh.bones[b].parent >= 0 ? m[mesh.bones[b].parent]
                                         : Eigen::Isometry3d(Eigen::Translation3d(shift));
        continue;
      }
      Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
      t.linear() =
          globals[f][j].linear() * rest[j].linear().transpose() * correction[b].toRotationMatrix();
      t.translation() = globals[f][j].translation() - t.linear() * mesh.bones[b].head;
      m[b] = t;
    }
    if (posed->triangles.size() != rest_mesh.triangles.size()) *posed = rest_mesh;
    SkinVertices(mesh, m, posed);
  };
  // The top of the head (headDistal) is the rendered head's, by the skinned_mesh model's rule
  // (HeadTop, skinned_mesh.h), "up" along the clip's neck -> Head_End direction.
  // The clip's Head_End is where the BVH conversion ended its head bone, which after the mesh's
  // uniform scaling lies inside the rendered head (with the MakeHuman body 65-70 mm below its
  // top on the CMU clips, 15 mm on Boxing_Toes); HumanEva's headDistal is the top of the
  // subject's head, and the tracker sees the rendered head. "head_top": "clip" keeps Head_End.
  double head_top_offset = 0;
  const auto head_link =
      std::find(link_names.begin(), link_names.end(), "head") - link_names.begin();
  if (mo.value("head_top", std::string("mesh")) == "mesh" &&
      head_link < static_cast<long>(link_names.size())) {
    Mesh posed;
    std::vector<Eigen::Vector3d> head;
    for (int f = 0; f < nf; ++f) {
      pose(f, &posed);
      const Eigen::Vector3d neck = endpoints[f].col(kHeadProximal),
                            top = endpoints[f].col(kHeadDistal);
      if (!neck.allFinite() || !top.allFinite()) continue;
      head.clear();
      for (size_t v = 0; v < posed.vertices.size(); ++v) {
        if (posed.vertex_link[v] == head_link) head.push_back(posed.vertices[v].cast<double>());
      }
      Eigen::Vector3d axis;
      double length = 0;
      if (!HeadTop(head, neck, (top - neck).normalized(), &axis, &length)) continue;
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
  extra["subject_dimensions"] = dims.MeasuredToJson();
  extra["subject_dimensions"]["foot_length"] = dims.foot_length;
  extra["subject_dimensions"]["ankles"] = dims.ankles;
  extra["ik"] = {{"rms_mm_mean", rms_mean}, {"max_mm", worst}};
  extra["mesh_scale"] = scale;
  extra["head_top_offset_mm"] = head_top_offset;
  (void)model;
  RenderSequence(scene, options, out_dir, progress, pose, endpoints, states,
                 "mocap_" + std::filesystem::path(file).stem().string(), extra);
}
}  // namespace mocap::synth_internal

namespace mocap {

void CheckSynthSources(const SynthOptions& options, const std::string& pointer) {
  if (options.mesh.is_object()) {
    const std::string mesh = options.mesh.value("file", "");
    if (!mesh.empty() && !std::filesystem::exists(mesh))
      throw ConfigError(pointer + "/mesh/file", mesh + ": no such file");
  }
  if (options.mocap.is_null()) return;
  BvhClip clip;
  try {
    clip = ReadBvh(options.mocap.at("file").get<std::string>());
  } catch (const std::exception& e) {
    throw ConfigError(pointer + "/mocap/file", e.what());
  }
  try {
    synth_internal::ClipFrames(clip, options);
  } catch (const std::exception& e) {
    throw ConfigError(pointer + "/mocap/first_frame", e.what());
  }
}

}  // namespace mocap
