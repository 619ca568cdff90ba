// Tests of the "skinned_mesh" body model plugin, compiled into the test binary and constructed
// through its exported factory, as the registry would.
#include "mocap/skinned_mesh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <thread>
#include <tuple>

#include "mocap/camera.h"
#include "mocap/config.h"
#include "mocap/plugin.h"
#include "mocap/render.h"
#include "mocap/skeleton.h"
#include "skinned_mesh_test_util.h"
#include "synth_internal.h"  // the synthesizer's labelling (framework/src, private)
#include "test_data.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;
using skinned_mesh_test::Create;
using skinned_mesh_test::MakeHumanMesh;
using skinned_mesh_test::WalkPose;

// The expected link of every MakeHuman bone, written out in full (independently of the
// plugin's table-plus-inheritance rule).
std::string ExpectedLink(const std::string& bone, bool ankles, bool chest = false) {
  static const std::map<std::string, std::string> kLinks = [] {
    std::map<std::string, std::string> m;
    for (const char* b : {"Hips", "LowerBack", "Spine", "Spine1", "LeftShoulder", "RightShoulder",
                          "LHipJoint", "RHipJoint"}) {
      m[b] = "torso";
    }
    for (const char* b : {"Neck", "Neck1", "Head"}) m[b] = "head";
    m["LeftArm"] = "left_upper_arm";
    m["RightArm"] = "right_upper_arm";
    for (const char* b :
         {"LeftForeArm", "LeftHand", "LThumb", "LeftFingerBase", "LeftHandFinger1"}) {
      m[b] = "left_lower_arm";
    }
    for (const char* b :
         {"RightForeArm", "RightHand", "RThumb", "RightFingerBase", "RightHandFinger1"}) {
      m[b] = "right_lower_arm";
    }
    m["LeftUpLeg"] = "left_upper_leg";
    m["RightUpLeg"] = "right_upper_leg";
    m["LeftLeg"] = "left_lower_leg";
    m["RightLeg"] = "right_lower_leg";
    for (const char* b : {"LeftFoot", "LeftToeBase"}) m[b] = "left_foot";
    for (const char* b : {"RightFoot", "RightToeBase"}) m[b] = "right_foot";
    return m;
  }();
  std::string link = kLinks.at(bone);
  for (const char* b : {"Spine", "Spine1", "LeftShoulder", "RightShoulder"}) {
    if (chest && bone == b) link = "chest";
  }
  if (!ankles && link == "left_foot") link = "left_lower_leg";
  if (!ankles && link == "right_foot") link = "right_lower_leg";
  return link;
}

// Distance from a sub-pixel point to the nearest marked pixel centre (searched within 4 px).
class PixelDistance {
 public:
  explicit PixelDistance(cv::Mat marked) : marked_(std::move(marked)) {}
  double operator()(double x, double y) const {
    double best = 1e9;
    const int cx = static_cast<int>(std::round(x)), cy = static_cast<int>(std::round(y));
    for (int yy = std::max(0, cy - 4); yy <= std::min(marked_.rows - 1, cy + 4); ++yy) {
      for (int xx = std::max(0, cx - 4); xx <= std::min(marked_.cols - 1, cx + 4); ++xx) {
        if (marked_.at<uchar>(yy, xx)) best = std::min(best, std::hypot(xx - x, yy - y));
      }
    }
    return best;
  }

 private:
  cv::Mat marked_;
};

// Pixels of the silhouette (labels >= 0) with a 4-neighbour outside it or off the image.
cv::Mat SilhouetteBoundary(const cv::Mat& labels) {
  cv::Mat out(labels.size(), CV_8U, cv::Scalar(0));
  for (int y = 0; y < labels.rows; ++y) {
    for (int x = 0; x < labels.cols; ++x) {
      if (labels.at<int>(y, x) < 0) continue;
      out.at<uchar>(y, x) = x == 0 || y == 0 || x == labels.cols - 1 || y == labels.rows - 1 ||
                            labels.at<int>(y, x - 1) < 0 || labels.at<int>(y, x + 1) < 0 ||
                            labels.at<int>(y - 1, x) < 0 || labels.at<int>(y + 1, x) < 0;
    }
  }
  return out;
}

// Pixels on the near side of a depth discontinuity: a 4-neighbour more than `jump_mm` farther.
cv::Mat DepthEdges(const cv::Mat& depth, float jump_mm) {
  cv::Mat out(depth.size(), CV_8U, cv::Scalar(0));
  for (int y = 1; y + 1 < depth.rows; ++y) {
    for (int x = 1; x + 1 < depth.cols; ++x) {
      const float z = depth.at<float>(y, x) + jump_mm;
      out.at<uchar>(y, x) = depth.at<float>(y, x - 1) > z || depth.at<float>(y, x + 1) > z ||
                            depth.at<float>(y - 1, x) > z || depth.at<float>(y + 1, x) > z;
    }
  }
  return out;
}

TEST(SkinnedMeshPlugin, InfoAndDefaultConstructionGeneratesAMesh) {
  const PluginInfo* info = mocap_plugin_info();
  EXPECT_STREQ(info->kind, "model");
  EXPECT_STREQ(info->name, "skinned_mesh");
  EXPECT_EQ(info->abi_version, static_cast<uint32_t>(MOCAP_PLUGIN_ABI_VERSION));

  const auto m = Create(Json::object());
  EXPECT_EQ(m->links().size(), 12u);
  EXPECT_EQ(m->StateSize(), 27);
  const Mesh& rest = m->RestMesh();
  ASSERT_GT(rest.triangles.size(), 1000u);
  ASSERT_FALSE(rest.edges.empty());
  for (const auto& e : rest.edges) ASSERT_GE(e.face1, 0);  // closed
  std::set<int> labels(rest.vertex_link.begin(), rest.vertex_link.end());
  EXPECT_EQ(labels.size(), 12u);
  EXPECT_EQ(*labels.begin(), 0);
  EXPECT_EQ(*labels.rbegin(), 11);
  Mesh posed;
  m->PoseMesh(m->DefaultPose(), &posed);
  for (size_t v = 0; v < posed.vertices.size(); ++v) ASSERT_EQ(posed.vertices[v], rest.vertices[v]);
  EXPECT_EQ(posed.vertex_link, rest.vertex_link);

  const auto hei = Create({{"ankles", false}, {"segments", 10}});
  EXPECT_EQ(hei->links().size(), 10u);
  EXPECT_EQ(hei->StateSize(), 25);
  const auto small = Create({{"target_triangles", 1000}});
  EXPECT_GE(small->RestMesh().triangles.size(), 800u);
  EXPECT_LE(small->RestMesh().triangles.size(), 1200u);
}

TEST(SkinnedMeshPlugin, RejectsBadOptions) {
  auto error = [](const Json& options) -> std::string {
    try {
      Create(options);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "(no error)";
  };
  EXPECT_NE(error({{"colour", 1}}).find("/model/colour: unknown key"), std::string::npos);
  EXPECT_NE(error({{"mesh", "no/such/mesh.obj"}}).find("/model/mesh: no/such/mesh.obj"),
            std::string::npos)
      << error({{"mesh", "no/such/mesh.obj"}});
  EXPECT_NE(error({{"default_pose", "sitting"}}).find("/model/default_pose"), std::string::npos);
  EXPECT_NE(error({{"bone_map", {{"Hips", "torso"}}}}).find("/model/bone_map"), std::string::npos);
  const std::string path = MakeHumanMesh();
  if (path.empty()) return;
  EXPECT_NE(error({{"mesh", path}, {"bone_map", {{"LeftArm", "wing"}}}})
                .find("/model/bone_map/LeftArm: unknown link \"wing\""),
            std::string::npos);
  EXPECT_NE(error({{"mesh", path}, {"bone_map", {{"Tail", "torso"}}}})
                .find("/model/bone_map/Tail: the mesh has no bone"),
            std::string::npos);
  EXPECT_NE(error({{"mesh", path}, {"torso_length", 5}}).find("/model/torso_length"),
            std::string::npos);
}

// The plugin only places a loaded mesh on the floor (z = 0) with its root bone above the origin.
Eigen::Vector3f PlacementShift(const SkinnedMesh& loaded) {
  float min_z = 1e9f;
  for (const auto& v : loaded.mesh.vertices) min_z = std::min(min_z, v.z());
  const Eigen::Vector3d root = loaded.bones[loaded.BoneIndex("Hips")].head;
  return {static_cast<float>(-root.x()), static_cast<float>(-root.y()), -min_z};
}

// The largest distance of a posed vertex from the loaded mesh's, placed (mm).
double MissOfTheLoadedMesh(const SkinnedMesh& loaded, const Mesh& posed) {
  const Eigen::Vector3f shift = PlacementShift(loaded);
  double worst = 0;
  for (size_t v = 0; v < posed.vertices.size(); ++v) {
    worst = std::max(
        worst, static_cast<double>((posed.vertices[v] - loaded.mesh.vertices[v] - shift).norm()));
  }
  return worst;
}

TEST(SkinnedMeshPlugin, PosedAtTheRestStateReproducesTheLoadedMesh) {
  REQUIRE_MAKEHUMAN(path);
  const SkinnedMesh loaded = LoadSkinnedMesh(path);
  const auto m = Create({{"mesh", path}, {"default_pose", "mesh"}});
  const State x_rest = m->DefaultPose();
  Mesh posed;
  m->PoseMesh(x_rest, &posed);
  ASSERT_EQ(posed.vertices.size(), loaded.mesh.vertices.size());
  ASSERT_EQ(posed.triangles, loaded.mesh.triangles);
  EXPECT_LT(MissOfTheLoadedMesh(loaded, posed), 1e-3);
  // The rest state is a valid state of the tracker.
  State reflected = x_rest;
  m->ReflectIntoLimits(&reflected);
  EXPECT_LT((reflected - x_rest).norm(), 1e-9) << x_rest.transpose();
  // The skeleton's default pose is the default otherwise; the rest mesh is posed at it.
  const auto d = Create({{"mesh", path}});
  Mesh at_default;
  d->PoseMesh(d->DefaultPose(), &at_default);
  for (size_t v = 0; v < at_default.vertices.size(); ++v) {
    ASSERT_EQ(at_default.vertices[v], d->RestMesh().vertices[v]);
  }
}

// With the chest the spine joint sits at the mesh's Spine bone, and the rest state, its chest
// straight, still reproduces the loaded mesh; bending the chest moves the arms and the head but
// leaves the legs where they were.
TEST(SkinnedMeshPlugin, TheChestSitsAtTheSpineBoneAndCarriesTheArmsAndHead) {
  REQUIRE_MAKEHUMAN(path);
  const SkinnedMesh loaded = LoadSkinnedMesh(path);
  const auto m = Create({{"mesh", path}, {"default_pose", "mesh"}, {"chest", true}});
  const auto* sk = dynamic_cast<const SkeletonBodyModel*>(m.get());
  ASSERT_NE(sk, nullptr);
  ASSERT_EQ(sk->chest_link(), 12);
  ASSERT_EQ(m->StateSize(), 30);
  const State x_rest = m->DefaultPose();
  EXPECT_EQ(x_rest.tail<3>(), Eigen::Vector3d::Zero());  // a straight spine at rest
  Mesh posed;
  m->PoseMesh(x_rest, &posed);
  EXPECT_LT(MissOfTheLoadedMesh(loaded, posed), 1e-3);
  const Eigen::Vector3f shift = PlacementShift(loaded);
  // The spine joint is the Spine bone's head (to the few mm that it lies off the pelvis-neck
  // line of the rigid torso's axis).
  const auto frames = m->ForwardKinematics(x_rest);
  const Eigen::Vector3d spine = loaded.bones[loaded.BoneIndex("Spine")].head + shift.cast<double>();
  EXPECT_LT((frames[sk->chest_link()].translation() - spine).norm(), 15.0);
  EXPECT_GT(sk->dimensions().chest_height, 150);
  EXPECT_LT(sk->dimensions().chest_height, sk->dimensions().torso_length - 200);
  // Bend the chest forward by 0.4 rad: arm and head vertices move, the legs' stay.
  State bent = x_rest;
  bent[28] = -0.4;
  Mesh moved;
  m->PoseMesh(bent, &moved);
  double legs = 0, arms = 0;
  for (size_t v = 0; v < moved.vertices.size(); ++v) {
    const std::string& link = m->links()[m->RestMesh().vertex_link[v]].name;
    const double d = (moved.vertices[v] - posed.vertices[v]).norm();
    if (link.find("leg") != std::string::npos || link.find("foot") != std::string::npos) {
      legs = std::max(legs, d);
    }
    if (link == "head" || link.find("arm") != std::string::npos) arms = std::max(arms, d);
  }
  EXPECT_LT(legs, 1e-3);
  EXPECT_GT(arms, 100.0);
}

TEST(SkinnedMeshPlugin, FittedSkeletonMatchesTheMeshJoints) {
  REQUIRE_MAKEHUMAN(path);
  const SkinnedMesh loaded = LoadSkinnedMesh(path);
  const auto m = Create({{"mesh", path}, {"default_pose", "mesh"}});
  Mesh posed;
  m->PoseMesh(m->DefaultPose(), &posed);
  const Eigen::Vector3d shift = (posed.vertices[0] - loaded.mesh.vertices[0]).cast<double>();
  auto joint = [&](const char* bone) { return loaded.bones[loaded.BoneIndex(bone)].head + shift; };
  const std::map<int, const char*> expected = {{kTorsoProximal, "Neck"},
                                               {kTorsoDistal, "Hips"},
                                               {kHeadProximal, "Neck"},
                                               {kLeftUpperArmProximal, "LeftArm"},
                                               {kLeftUpperArmDistal, "LeftForeArm"},
                                               {kLeftLowerArmProximal, "LeftForeArm"},
                                               {kLeftLowerArmDistal, "LeftHand"},
                                               {kRightUpperArmProximal, "RightArm"},
                                               {kRightUpperArmDistal, "RightForeArm"},
                                               {kRightLowerArmProximal, "RightForeArm"},
                                               {kRightLowerArmDistal, "RightHand"},
                                               {kLeftUpperLegProximal, "LeftUpLeg"},
                                               {kLeftUpperLegDistal, "LeftLeg"},
                                               {kLeftLowerLegProximal, "LeftLeg"},
                                               {kLeftLowerLegDistal, "LeftFoot"},
                                               {kRightUpperLegProximal, "RightUpLeg"},
                                               {kRightUpperLegDistal, "RightLeg"},
                                               {kRightLowerLegProximal, "RightLeg"},
                                               {kRightLowerLegDistal, "RightFoot"}};
  const Endpoints e = m->ComputeEndpoints(m->DefaultPose());
  double worst = 0;
  std::cout << "[ info ] endpoint misses (mm):";
  for (const auto& [endpoint, bone] : expected) {
    const double miss = (e.col(endpoint) - joint(bone)).norm();
    EXPECT_LT(miss, 10.0) << EndpointName(endpoint) << " vs " << bone;
    worst = std::max(worst, miss);
    std::cout << " " << EndpointName(endpoint) << " " << std::round(miss * 10) / 10;
  }
  std::cout << "\n";
  // The top of the head is the mesh's highest point.
  float top = -1e9f;
  for (const auto& v : posed.vertices) top = std::max(top, v.z());
  EXPECT_NEAR(e(2, kHeadDistal), top, 15.0);
  std::cout << "[ info ] fitted joints: worst endpoint miss " << worst << " mm\n";

  // Dimensions are fitted (MakeHuman: pelvis-neck 516 mm, upper arm 228 mm, ...) unless given.
  const auto* s = dynamic_cast<const SkeletonBodyModel*>(m.get());
  ASSERT_NE(s, nullptr);
  const BodyDimensions& d = s->dimensions();
  EXPECT_NEAR(d.torso_length, (joint("Neck") - joint("Hips")).norm(), 1e-6);
  EXPECT_NEAR(d.upper_arm_length, (joint("LeftForeArm") - joint("LeftArm")).norm(), 1e-6);
  EXPECT_NEAR(d.lower_leg_length, (joint("LeftFoot") - joint("LeftLeg")).norm(), 1e-6);
  EXPECT_TRUE(d.ankles);
  std::cout << "[ info ] fitted dimensions: torso " << d.torso_length << " head " << d.head_length
            << " shoulder_half_width " << d.shoulder_half_width << " shoulder_height "
            << d.shoulder_height << " hip_half_width " << d.hip_half_width << " hip_drop "
            << d.hip_drop << " upper_arm " << d.upper_arm_length << " lower_arm "
            << d.lower_arm_length << " upper_leg " << d.upper_leg_length << " lower_leg "
            << d.lower_leg_length << " foot " << d.foot_length << "\n";
  std::cout << "[ info ] X_rest: " << m->DefaultPose().transpose() << "\n";
  const auto o = Create({{"mesh", path}, {"upper_arm_length", 300}});
  const auto& od = dynamic_cast<const SkeletonBodyModel&>(*o).dimensions();
  EXPECT_EQ(od.upper_arm_length, 300);
  EXPECT_EQ(od.torso_length, d.torso_length);
}

double SignedVolume(const Mesh& m) {
  double v = 0;
  for (const auto& t : m.triangles) {
    v += m.vertices[t[0]].cast<double>().dot(
        m.vertices[t[1]].cast<double>().cross(m.vertices[t[2]].cast<double>()));
  }
  return v / 6;
}

TEST(SkinnedMeshPlugin, ColladaMeshGivesTheSameModelAndPosesStayOutward) {
  REQUIRE_MAKEHUMAN(path);
  const std::string dae = fs::path(path).replace_extension(".dae").string();
  const auto a = Create({{"mesh", path}, {"default_pose", "mesh"}});
  const auto b = Create({{"mesh", dae}, {"default_pose", "mesh"}});
  const auto& da = dynamic_cast<const SkeletonBodyModel&>(*a).dimensions();
  const auto& db = dynamic_cast<const SkeletonBodyModel&>(*b).dimensions();
  EXPECT_NEAR(da.torso_length, db.torso_length, 1e-3);
  EXPECT_NEAR(da.head_length, db.head_length, 1e-3);
  EXPECT_NEAR(da.upper_arm_length, db.upper_arm_length, 1e-3);
  EXPECT_NEAR(da.lower_arm_length, db.lower_arm_length, 1e-3);
  EXPECT_NEAR(da.lower_leg_length, db.lower_leg_length, 1e-3);
  EXPECT_NEAR(da.foot_length, db.foot_length, 1e-3);
  EXPECT_LT((a->DefaultPose() - b->DefaultPose()).cwiseAbs().maxCoeff(), 1e-3);
  for (const BodyModel* m : {a.get(), b.get()}) {
    Mesh posed;
    m->PoseMesh(WalkPose(*m), &posed);
    // Outward winding survives posing (the occlusion test of the contour synthesis culls
    // back faces); a body is about 0.07 m^3.
    EXPECT_GT(SignedVolume(posed), 0.05e9);
    EXPECT_NEAR(SignedVolume(posed) / SignedVolume(m->RestMesh()), 1.0, 0.05);
  }
}

// The generated mesh (no shared data needed): its bones are named after the links, so every
// vertex's label must be the link its dominant bone is named after, at rest and posed.
TEST(SkinnedMeshPlugin, GeneratedMeshLabelsAreTheLinkOfTheDominantBone) {
  for (bool ankles : {true, false}) {
    const auto m = Create({{"ankles", ankles}});
    const auto* skeleton = dynamic_cast<const SkeletonBodyModel*>(m.get());
    ASSERT_NE(skeleton, nullptr);
    const SkinnedMesh generated = GenerateSkinnedMesh(*skeleton);  // what the plugin generated
    const Mesh& rest = m->RestMesh();
    ASSERT_EQ(rest.vertex_link.size(), generated.mesh.vertices.size());
    std::set<int> seen;
    for (size_t v = 0; v < rest.vertex_link.size(); ++v) {
      ASSERT_EQ(m->links()[rest.vertex_link[v]].name,
                generated.bones[generated.mesh.vertex_link[v]].name)
          << "vertex " << v;
      seen.insert(rest.vertex_link[v]);
    }
    EXPECT_EQ(seen.size(), m->links().size());
    Mesh posed;
    m->PoseMesh(WalkPose(*m), &posed);
    EXPECT_EQ(posed.vertex_link, rest.vertex_link);
  }
}

TEST(SkinnedMeshPlugin, LabelsAreTheLinkOfTheDominantBone) {
  REQUIRE_MAKEHUMAN(path);
  const SkinnedMesh loaded = LoadSkinnedMesh(path);
  for (const auto& [ankles, chest] : {std::pair{true, false}, {false, false}, {true, true}}) {
    const auto m = Create({{"mesh", path}, {"ankles", ankles}, {"chest", chest}});
    const Mesh& rest = m->RestMesh();
    ASSERT_EQ(rest.vertex_link.size(), loaded.mesh.vertices.size());
    std::set<int> seen;
    for (size_t v = 0; v < rest.vertex_link.size(); ++v) {
      const std::string& bone = loaded.bones[loaded.mesh.vertex_link[v]].name;
      ASSERT_EQ(m->links()[rest.vertex_link[v]].name, ExpectedLink(bone, ankles, chest))
          << "vertex " << v << " dominated by " << bone;
      seen.insert(rest.vertex_link[v]);
    }
    EXPECT_EQ(seen.size(), m->links().size());
    Mesh posed;
    m->PoseMesh(WalkPose(*m), &posed);
    EXPECT_EQ(posed.vertex_link, rest.vertex_link);
  }
  // bone_map overrides the table: the hands become part of the upper arm.
  const auto m = Create({{"mesh", path}, {"bone_map", {{"LeftForeArm", "left_upper_arm"}}}});
  for (size_t v = 0; v < loaded.mesh.vertices.size(); ++v) {
    const std::string& bone = loaded.bones[loaded.mesh.vertex_link[v]].name;
    if (bone == "LeftHand") {
      ASSERT_EQ(m->links()[m->RestMesh().vertex_link[v]].name, "left_lower_arm");
    } else if (bone == "LeftForeArm") {
      ASSERT_EQ(m->links()[m->RestMesh().vertex_link[v]].name, "left_upper_arm");
    }
  }
}

std::vector<std::string> LinkNames(const BodyModel& m) {
  std::vector<std::string> names;
  for (const LinkInfo& l : m.links()) names.push_back(l.name);
  return names;
}

// The mocap synthesizer dresses and labels its mesh by the plugin's bone -> link rule: every
// vertex of the generated mesh gets the same link from both. The synthesizer generates its mesh
// with feet whatever the model: on a model without ankles the feet join the lower legs.
TEST(SkinnedMeshPlugin, TheSynthesizerLinksTheGeneratedMeshsBonesAsThePlugin) {
  for (bool ankles : {true, false}) {
    SCOPED_TRACE(ankles ? "ankles" : "no ankles");
    const auto m = Create({{"ankles", ankles}});
    const auto* skeleton = dynamic_cast<const SkeletonBodyModel*>(m.get());
    ASSERT_NE(skeleton, nullptr);
    const std::vector<std::string> names = LinkNames(*m);
    const SkinnedMesh generated = GenerateSkinnedMesh(*skeleton);  // what the plugin generated
    EXPECT_EQ(synth_internal::MocapRestMesh(generated, names).vertex_link,
              m->RestMesh().vertex_link);
    BodyDimensions with_feet;
    with_feet.ankles = true;
    const SkinnedMesh synth_mesh = GenerateSkinnedMesh(KinematicSkeleton(with_feet));
    const Mesh labelled = synth_internal::MocapRestMesh(synth_mesh, names);
    for (size_t v = 0; v < labelled.vertices.size(); ++v) {
      std::string bone = synth_mesh.bones[synth_mesh.mesh.vertex_link[v]].name;
      if (!ankles && bone == "left_foot") bone = "left_lower_leg";
      if (!ankles && bone == "right_foot") bone = "right_lower_leg";
      ASSERT_EQ(names[labelled.vertex_link[v]], bone) << "vertex " << v;
    }
  }
}

// The same on the MakeHuman rig: each of its 31 bones goes to the link of the README's table
// (collars to the torso, thumbs and fingers with the hand), and every vertex the synthesizer
// renders carries the plugin's label.
TEST(SkinnedMeshPlugin, TheSynthesizerLinksTheMakeHumanBonesAsThePlugin) {
  REQUIRE_MAKEHUMAN(path);
  const SkinnedMesh loaded = LoadSkinnedMesh(path);
  ASSERT_EQ(loaded.bones.size(), 31u);
  for (bool ankles : {true, false}) {
    SCOPED_TRACE(ankles ? "ankles" : "no ankles");
    const auto m = Create({{"mesh", path}, {"ankles", ankles}});
    const std::vector<std::string> names = LinkNames(*m);
    const std::vector<int> links = BoneLinks(loaded, names);
    for (size_t b = 0; b < loaded.bones.size(); ++b) {
      EXPECT_EQ(names[links[b]], ExpectedLink(loaded.bones[b].name, ankles))
          << loaded.bones[b].name;
    }
    const Mesh labelled = synth_internal::MocapRestMesh(loaded, names);
    const Mesh& rest = m->RestMesh();
    ASSERT_EQ(labelled.vertex_link.size(), rest.vertex_link.size());
    for (size_t v = 0; v < rest.vertex_link.size(); ++v) {
      ASSERT_EQ(labelled.vertex_link[v], rest.vertex_link[v])
          << "vertex " << v << " dominated by " << loaded.bones[loaded.mesh.vertex_link[v]].name;
    }
  }
}

TEST(SkinnedMeshPlugin, TheLeftElbowMovesOnlyVerticesWeightedToTheLeftForearm) {
  REQUIRE_MAKEHUMAN(path);
  const SkinnedMesh loaded = LoadSkinnedMesh(path);
  const auto m = Create({{"mesh", path}});
  const State x = WalkPose(*m);
  State y = x;
  y[m->links()[m->LinkIndex("left_lower_arm")].dof_offset] += 0.5;
  Mesh a, b;
  m->PoseMesh(x, &a);
  m->PoseMesh(y, &b);
  int moved = 0;
  for (size_t v = 0; v < a.vertices.size(); ++v) {
    double forearm = 0;
    for (const auto& [bone, w] : loaded.weights[v]) {
      if (ExpectedLink(loaded.bones[bone].name, true) == "left_lower_arm") forearm += w;
    }
    const bool did_move = a.vertices[v] != b.vertices[v];
    moved += did_move;
    if (forearm == 0) {
      ASSERT_FALSE(did_move) << "vertex " << v << " has no forearm weight";
    } else if (forearm > 1e-3) {
      ASSERT_TRUE(did_move) << "vertex " << v << " has forearm weight " << forearm;
    }
  }
  EXPECT_GT(moved, 50);
}

// The model fragments of a posed mesh against its rendering, from three cameras:
//  - every fragment lies on the rendered silhouette (within 1.5 px of the mask);
//  - the outer silhouette boundary is covered: >= 99% of its pixels within 2.5 px of a fragment
//    (a hole, a missing contour or an occlusion test removing visible contours would fail);
//  - most fragments lie on the outer boundary (within 1.5 px), and nearly all of the rest on a
//    depth discontinuity inside it (an arm in front of the body). Not all: occluding contours
//    of concave details are genuinely contours without a large depth jump (nose, lips, fingers,
//    and for the generated tubes the seams where two tubes overlap, whose hidden caps peek out
//    within the occlusion test's 30 mm tolerance). With inverted winding the occlusion z-buffer
//    culls the front faces and keeps hidden contours, which these fractions catch;
//  - labels: a fragment on the outer boundary carries a link rendered within 2 px of it.
void ExpectContoursOnTheSilhouette(const BodyModel& m, const State& x, const std::string& what) {
  Mesh posed;
  m.PoseMesh(x, &posed);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& v : posed.vertices) centre += v.cast<double>();
  centre /= static_cast<double>(posed.vertices.size());
  int camera_index = 0;
  for (const Eigen::Vector3d& dir : {Eigen::Vector3d(0.3, 1, 0.1), Eigen::Vector3d(1, -0.2, 0.15),
                                     Eigen::Vector3d(-0.7, -0.7, 0.3)}) {
    const Camera camera =
        MakeLookAtCamera("C" + std::to_string(++camera_index), centre + 4000 * dir.normalized(),
                         centre, Eigen::Vector3d::UnitZ(), 640, 480, 700);
    const RenderBuffers buffers = RasterizeMesh(posed, camera, RasterOptions());
    const std::vector<Fragment> fragments =
        SynthesizeContourFragments(posed, camera, ContourOptions());
    ASSERT_GT(fragments.size(), 300u) << what;
    const cv::Mat boundary = SilhouetteBoundary(buffers.labels);
    const PixelDistance outer(boundary);
    const PixelDistance inner(DepthEdges(buffers.depth, 40.f));
    cv::Mat mask = buffers.labels >= 0;
    mask.setTo(1, mask);
    const PixelDistance on_mask(mask);
    cv::Mat fragment_pixels(buffers.labels.size(), CV_8U, cv::Scalar(0));
    int on_outer = 0, on_any = 0, off_body = 0, label_ok = 0;
    for (const Fragment& f : fragments) {
      fragment_pixels.at<uchar>(static_cast<int>(std::round(f.y)),
                                static_cast<int>(std::round(f.x))) = 1;
      off_body += on_mask(f.x, f.y) > 1.5;
      const bool o = outer(f.x, f.y) <= 1.5;
      on_outer += o;
      on_any += o || inner(f.x, f.y) <= 1.5;
      if (!o) continue;
      bool found = false;
      for (int dy = -2; dy <= 2 && !found; ++dy) {
        for (int dx = -2; dx <= 2 && !found; ++dx) {
          const int yy = static_cast<int>(std::round(f.y)) + dy,
                    xx = static_cast<int>(std::round(f.x)) + dx;
          if (yy < 0 || xx < 0 || yy >= buffers.labels.rows || xx >= buffers.labels.cols) continue;
          found = buffers.labels.at<int>(yy, xx) == f.link;
        }
      }
      label_ok += found;
    }
    const PixelDistance to_fragment(fragment_pixels);
    int boundary_pixels = 0, uncovered = 0;
    for (int r = 0; r < boundary.rows; ++r) {
      for (int c = 0; c < boundary.cols; ++c) {
        if (!boundary.at<uchar>(r, c)) continue;
        ++boundary_pixels;
        uncovered += to_fragment(c, r) > 2.5;
      }
    }
    const double n = static_cast<double>(fragments.size());
    std::cout << "[ info ] " << what << " " << camera.name << ": " << fragments.size()
              << " fragments, " << on_outer / n << " on the outer silhouette, " << on_any / n
              << " on it or a depth edge; " << uncovered << " of " << boundary_pixels
              << " boundary pixels uncovered\n";
    EXPECT_EQ(off_body, 0) << what << " " << camera.name;
    EXPECT_LE(uncovered, boundary_pixels / 100) << what << " " << camera.name;
    EXPECT_GE(on_outer / n, 0.55) << what << " " << camera.name;
    EXPECT_GE(on_any / n, 0.8) << what << " " << camera.name;
    EXPECT_GE(label_ok, 0.95 * on_outer) << what << " " << camera.name;
  }
}

TEST(SkinnedMeshPlugin, ContourFragmentsLieOnTheRenderedSilhouette) {
  const auto generated = Create(Json::object());
  ExpectContoursOnTheSilhouette(*generated, WalkPose(*generated), "generated");
  const std::string path = MakeHumanMesh();
  if (path.empty()) GTEST_SKIP() << "../shared/data/makehuman-male not found";
  const auto m = Create({{"mesh", path}});
  ExpectContoursOnTheSilhouette(*m, m->DefaultPose(), "makehuman rest");
  ExpectContoursOnTheSilhouette(*m, WalkPose(*m), "makehuman walk");
  const auto small = Create({{"mesh", path}, {"target_triangles", 1000}});
  EXPECT_GE(small->RestMesh().triangles.size(), 800u);
  EXPECT_LE(small->RestMesh().triangles.size(), 1200u);
  ExpectContoursOnTheSilhouette(*small, WalkPose(*small), "makehuman 1000 triangles");
}

// Its speed is measured by `mocap bench` (posing the mesh), not here.
TEST(SkinnedMeshPlugin, PoseMeshIsThreadSafe) {
  const std::string path = MakeHumanMesh();
  const auto m = path.empty() ? Create(Json::object()) : Create({{"mesh", path}});
  std::vector<State> poses;
  for (int k = 0; k < 16; ++k) {
    State x = WalkPose(*m);
    x[m->links()[m->LinkIndex("left_upper_leg")].dof_offset + 1] = 0.05 * k;
    x[m->links()[m->LinkIndex("right_lower_arm")].dof_offset] = 0.1 * k;
    poses.push_back(x);
  }
  std::vector<Mesh> serial(poses.size()), parallel(poses.size());
  for (size_t k = 0; k < poses.size(); ++k) m->PoseMesh(poses[k], &serial[k]);
  std::thread t1([&] {
    for (size_t k = 0; k < poses.size(); k += 2) m->PoseMesh(poses[k], &parallel[k]);
  });
  std::thread t2([&] {
    for (size_t k = 1; k < poses.size(); k += 2) m->PoseMesh(poses[k], &parallel[k]);
  });
  t1.join();
  t2.join();
  for (size_t k = 0; k < poses.size(); ++k) EXPECT_EQ(serial[k].vertices, parallel[k].vertices);
}

}  // namespace
}  // namespace mocap
