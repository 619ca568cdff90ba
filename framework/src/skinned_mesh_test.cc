#include "mocap/skinned_mesh.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <random>

#include "test_data.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

// shared/data/makehuman-male (README: read it from ../shared/data relative to the project
// root; tests skip where it is absent). MOCAP_SHARED_DATA overrides the location.
std::string MakeHumanDir() {
  const std::string mesh = testing::SharedFile("makehuman-male/mesh.obj");
  return mesh.empty() ? "" : fs::path(mesh).parent_path().string();
}

#define REQUIRE_MAKEHUMAN(dir)                                                               \
  const std::string dir = MakeHumanDir();                                                    \
  if (dir.empty()) {                                                                         \
    GTEST_SKIP() << "../shared/data/makehuman-male not found (set MOCAP_SHARED_DATA to the " \
                    "shared data folder to run this test)";                                  \
  }

double SignedVolume(const Mesh& m) {
  double v = 0;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d a = m.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = m.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = m.vertices[t[2]].cast<double>();
    v += a.dot(b.cross(c));
  }
  return v / 6;
}

int BorderEdges(const Mesh& m) {
  int n = 0;
  for (const auto& e : m.edges) n += e.face1 < 0;
  return n;
}

int NonManifoldEdges(const Mesh& m) {
  std::map<std::pair<int, int>, int> count;
  for (const auto& t : m.triangles) {
    for (int k = 0; k < 3; ++k) {
      ++count[{std::min(t[k], t[(k + 1) % 3]), std::max(t[k], t[(k + 1) % 3])}];
    }
  }
  int n = 0;
  for (const auto& [edge, c] : count) n += c > 2;
  return n;
}

// Weights positive, normalised, and vertex_link = the dominant bone.
void ExpectValidWeights(const SkinnedMesh& s) {
  ASSERT_EQ(s.weights.size(), s.mesh.vertices.size());
  ASSERT_EQ(s.mesh.vertex_link.size(), s.mesh.vertices.size());
  for (size_t v = 0; v < s.weights.size(); ++v) {
    ASSERT_FALSE(s.weights[v].empty()) << v;
    double sum = 0, best = -1;
    int dominant = -1;
    for (const auto& [bone, w] : s.weights[v]) {
      ASSERT_GE(bone, 0);
      ASSERT_LT(bone, static_cast<int>(s.bones.size()));
      EXPECT_GT(w, 0.f);
      sum += w;
      if (w > best) {
        best = w;
        dominant = bone;
      }
    }
    EXPECT_NEAR(sum, 1.0, 1e-5) << "vertex " << v;
    EXPECT_EQ(s.mesh.vertex_link[v], dominant) << "vertex " << v;
  }
}

Eigen::AlignedBox3f Bounds(const Mesh& m) {
  Eigen::AlignedBox3f box;
  for (const auto& v : m.vertices) box.extend(v);
  return box;
}

TEST(LoadSkinnedMesh, ObjCountsUnitsAndAxes) {
  REQUIRE_MAKEHUMAN(dir);
  const SkinnedMesh s = LoadSkinnedMesh(dir + "/mesh.obj");
  EXPECT_EQ(s.mesh.vertices.size(), 1591u);
  EXPECT_EQ(s.mesh.triangles.size(), 3140u);
  EXPECT_EQ(s.bones.size(), 31u);
  ExpectValidWeights(s);
  EXPECT_FALSE(s.mesh.edges.empty());

  // Millimetres, z up: the height is the largest extent, about 1.66 m.
  const Eigen::AlignedBox3f box = Bounds(s.mesh);
  const Eigen::Vector3f size = box.sizes();
  EXPECT_NEAR(size.z(), 1660, 20);
  EXPECT_GT(size.z(), size.x());
  EXPECT_GT(size.z(), size.y());
  // The head on top, the feet at the bottom.
  const SkinBone& head = s.bones[s.BoneIndex("Head")];
  EXPECT_GT(head.head.z(), box.max().z() - 200);
  for (const char* foot : {"LeftFoot", "RightFoot"}) {
    ASSERT_GE(s.BoneIndex(foot), 0);
    EXPECT_LT(s.bones[s.BoneIndex(foot)].head.z(), box.min().z() + 150) << foot;
  }
  // Facing +y: the toes are in front of the ankles, and the toe tips in front of the heels.
  for (const std::string side : {"Left", "Right"}) {
    const SkinBone& foot = s.bones[s.BoneIndex(side + "Foot")];
    const SkinBone& toe = s.bones[s.BoneIndex(side + "ToeBase")];
    EXPECT_GT(toe.head.y(), foot.head.y() + 50) << side;
    float heel = 1e9f, tip = -1e9f;
    for (size_t v = 0; v < s.mesh.vertices.size(); ++v) {
      const std::string& bone = s.bones[s.mesh.vertex_link[v]].name;
      if (bone == side + "Foot" || bone == side + "ToeBase") {
        heel = std::min(heel, s.mesh.vertices[v].y());
        tip = std::max(tip, s.mesh.vertices[v].y());
      }
    }
    EXPECT_GT(tip - foot.head.y(), 2 * (foot.head.y() - heel)) << side;
  }
  // The subject's right side is +x: "Left*" bones at -x, "Right*" at +x.
  for (const SkinBone& b : s.bones) {
    if (b.name.rfind("Left", 0) == 0) {
      EXPECT_LT(b.head.x(), -10) << b.name;
    } else if (b.name.rfind("Right", 0) == 0) {
      EXPECT_GT(b.head.x(), 10) << b.name;
    }
  }
  // Outward winding: positive volume, most normals away from the centroid; nearly closed.
  EXPECT_GT(SignedVolume(s.mesh), 0.04e9);  // a body is ~0.07 m^3
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& v : s.mesh.vertices) c += v.cast<double>();
  c /= static_cast<double>(s.mesh.vertices.size());
  int away = 0;
  for (const auto& t : s.mesh.triangles) {
    const Eigen::Vector3d a = s.mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = s.mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d d = s.mesh.vertices[t[2]].cast<double>();
    away += (b - a).cross(d - a).dot((a + b + d) / 3 - c) > 0;
  }
  EXPECT_GT(away, static_cast<int>(s.mesh.triangles.size()) / 2);
  EXPECT_LT(BorderEdges(s.mesh), static_cast<int>(s.mesh.edges.size()) / 50);
  EXPECT_EQ(NonManifoldEdges(s.mesh), 0);
}

TEST(LoadSkinnedMesh, ColladaAgreesWithObj) {
  REQUIRE_MAKEHUMAN(dir);
  const SkinnedMesh obj = LoadSkinnedMesh(dir + "/mesh.obj");
  const SkinnedMesh dae = LoadSkinnedMesh(dir + "/mesh.dae");
  EXPECT_EQ(dae.bones.size(), 31u);
  EXPECT_EQ(dae.mesh.triangles.size(), obj.mesh.triangles.size());
  ExpectValidWeights(dae);
  const Eigen::AlignedBox3f a = Bounds(obj.mesh), b = Bounds(dae.mesh);
  EXPECT_LT((a.min() - b.min()).cwiseAbs().maxCoeff(), 1.0f);
  EXPECT_LT((a.max() - b.max()).cwiseAbs().maxCoeff(), 1.0f);
  const bool same_count = dae.mesh.vertices.size() == obj.mesh.vertices.size();
  EXPECT_TRUE(same_count) << dae.mesh.vertices.size() << " vertices after joining";
  // Same hierarchy and heads (by name; the bone order differs).
  for (const SkinBone& bone : dae.bones) {
    const int i = obj.BoneIndex(bone.name);
    ASSERT_GE(i, 0) << bone.name;
    EXPECT_LT((bone.head - obj.bones[i].head).norm(), 1e-3) << bone.name;
    const std::string parent = bone.parent < 0 ? "" : dae.bones[bone.parent].name;
    const std::string obj_parent =
        obj.bones[i].parent < 0 ? "" : obj.bones[obj.bones[i].parent].name;
    EXPECT_EQ(parent, obj_parent) << bone.name;
  }
  // Every COLLADA vertex is an OBJ vertex with the same weights (the vertex order differs).
  int mismatched = 0;
  for (size_t v = 0; v < dae.mesh.vertices.size(); ++v) {
    size_t nearest = 0;
    float best = 1e30f;
    for (size_t u = 0; u < obj.mesh.vertices.size(); ++u) {
      const float d = (obj.mesh.vertices[u] - dae.mesh.vertices[v]).squaredNorm();
      if (d < best) {
        best = d;
        nearest = u;
      }
    }
    std::map<std::string, float> wd, wo;
    for (const auto& [bone, w] : dae.weights[v]) wd[dae.bones[bone].name] = w;
    for (const auto& [bone, w] : obj.weights[nearest]) wo[obj.bones[bone].name] = w;
    bool same = std::sqrt(best) < 1e-3f && wd.size() == wo.size();
    for (const auto& [name, w] : wd) {
      same = same && wo.count(name) && std::abs(wo[name] - w) < 1e-3f;
    }
    mismatched += !same;
  }
  EXPECT_EQ(mismatched, 0);
}

TEST(LoadSkinnedMesh, ErrorsNameTheFile) {
  const fs::path dir =
      fs::temp_directory_path() / ("skinned_mesh_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return (dir / name).string();
  };
  auto message = [](const std::string& path) -> std::string {
    try {
      LoadSkinnedMesh(path);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "(no error)";
  };
  EXPECT_NE(message((dir / "missing.obj").string()).find("missing.obj"), std::string::npos);
  const std::string obj = write("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_NE(message(obj).find("skeleton.txt"), std::string::npos) << message(obj);
  write("skeleton.txt", "Root - 0 0 0 0 1 0\nTip Nope 0 1 0 0 2 0\n");
  EXPECT_NE(message(obj).find("skeleton.txt:2"), std::string::npos) << message(obj);
  write("skeleton.txt", "Root - 0 0 0 0 1 0\n");
  write("weights.txt", "0 1 Root 1\n1 1 Root 1\n2 1 Elsewhere 1\n");
  EXPECT_NE(message(obj).find("weights.txt:3"), std::string::npos) << message(obj);
  write("weights.txt", "0 1 Root 1\n1 1 Root 1\n2 1 Root 1\n");
  const std::string bad = write("bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 7\n");
  EXPECT_NE(message(bad).find("bad.obj:3"), std::string::npos) << message(bad);
  // A valid triangle: a quad fan in the file order, metres -> mm, y-up -> z-up.
  const std::string quad =
      write("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1 4/1\n");
  write("weights.txt", "0 1 Root 1\n1 1 Root 1\n2 1 Root 1\n3 1 Root 0.5\n");
  const SkinnedMesh s = LoadSkinnedMesh(quad);
  EXPECT_EQ(s.mesh.triangles.size(), 2u);
  EXPECT_TRUE(s.mesh.vertices[1].isApprox(Eigen::Vector3f(-1000, 0, 0)));
  EXPECT_TRUE(s.mesh.vertices[3].isApprox(Eigen::Vector3f(0, 0, 1000)));
  EXPECT_FLOAT_EQ(s.weights[3][0].second, 1.f);  // normalised
  const std::string assimp_bad = write("nonsense.dae", "<COLLADA>broken");
  EXPECT_NE(message(assimp_bad).find("nonsense.dae"), std::string::npos);
  fs::remove_all(dir);
}

TEST(SkinVertices, IdentityReproducesTheRestMeshExactly) {
  std::vector<SkinnedMesh> meshes;
  BodyDimensions d;
  d.ankles = true;
  const KinematicSkeleton skeleton(d);
  meshes.push_back(GenerateSkinnedMesh(skeleton));
  const std::string dir = MakeHumanDir();
  if (!dir.empty()) meshes.push_back(LoadSkinnedMesh(dir + "/mesh.obj"));
  for (const SkinnedMesh& s : meshes) {
    Mesh posed;
    SkinVertices(s, std::vector<Eigen::Isometry3d>(s.bones.size(), Eigen::Isometry3d::Identity()),
                 &posed);
    ASSERT_EQ(posed.vertices.size(), s.mesh.vertices.size());
    EXPECT_EQ(posed.triangles.size(), s.mesh.triangles.size());
    EXPECT_EQ(posed.edges.size(), s.mesh.edges.size());
    for (size_t v = 0; v < posed.vertices.size(); ++v) {
      ASSERT_EQ(posed.vertices[v], s.mesh.vertices[v]) << v;
    }
  }
}

TEST(SkinVertices, BlendsTheBoneTransforms) {
  BodyDimensions d;
  const KinematicSkeleton skeleton(d);
  const SkinnedMesh s = GenerateSkinnedMesh(skeleton);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::Isometry3d> m(s.bones.size());
  for (auto& t : m) {
    t = Eigen::Isometry3d::Identity();
    t.linear() = Eigen::AngleAxisd(u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized())
                     .toRotationMatrix();
    t.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 300;
  }
  Mesh posed;
  SkinVertices(s, m, &posed);
  for (size_t v = 0; v < s.weights.size(); ++v) {
    Eigen::Vector3d expected = Eigen::Vector3d::Zero();
    for (const auto& [bone, w] : s.weights[v]) {
      expected += w * (m[bone] * s.mesh.vertices[v].cast<double>());
    }
    ASSERT_LT((posed.vertices[v].cast<double>() - expected).norm(), 1e-2) << v;
  }
  // One rigid motion for all bones moves the mesh rigidly.
  std::vector<Eigen::Isometry3d> same(s.bones.size(), m[0]);
  SkinVertices(s, same, &posed);
  for (size_t v = 0; v < s.weights.size(); ++v) {
    ASSERT_LT((posed.vertices[v].cast<double>() - m[0] * s.mesh.vertices[v].cast<double>()).norm(),
              1e-2);
  }
  EXPECT_THROW(SkinVertices(s, std::vector<Eigen::Isometry3d>(2), &posed), std::invalid_argument);
}

TEST(GenerateSkinnedMesh, ClosedOutwardTubesWithSmoothJointWeights) {
  // Without ankles, with them, and with the chest (the torso's tube cut at the spine joint).
  for (const auto& [ankles, chest] : {std::pair{false, false}, {true, false}, {true, true}}) {
    BodyDimensions d;
    d.ankles = ankles;
    d.chest = chest;
    const KinematicSkeleton skeleton(d);
    const SkinnedMesh s = GenerateSkinnedMesh(skeleton);
    ASSERT_EQ(s.bones.size(), skeleton.links().size());
    for (size_t b = 0; b < s.bones.size(); ++b) {
      EXPECT_EQ(s.bones[b].name, skeleton.links()[b].name);
      EXPECT_EQ(s.bones[b].parent, skeleton.links()[b].parent);
    }
    ExpectValidWeights(s);
    EXPECT_EQ(BorderEdges(s.mesh), 0);
    EXPECT_EQ(NonManifoldEdges(s.mesh), 0);
    EXPECT_EQ(s.mesh.edges.size() * 2, s.mesh.triangles.size() * 3);
    EXPECT_GT(SignedVolume(s.mesh), 0.03e9);
    // Every face points away from its own link's axis (each tube is star-shaped about it).
    const auto frames = skeleton.ForwardKinematics(skeleton.DefaultPose());
    for (const auto& t : s.mesh.triangles) {
      const int l = s.mesh.vertex_link[t[0]];
      const Eigen::Vector3d a = s.mesh.vertices[t[0]].cast<double>();
      const Eigen::Vector3d b = s.mesh.vertices[t[1]].cast<double>();
      const Eigen::Vector3d c = s.mesh.vertices[t[2]].cast<double>();
      const Eigen::Vector3d local = frames[l].inverse() * ((a + b + c) / 3);
      const Eigen::Vector3d axis = skeleton.LinkAxis(l);
      const double along = std::clamp(local.dot(axis), 0.0, skeleton.LinkLength(l));
      const Eigen::Vector3d out = frames[l].linear() * (local - axis * along);
      if (out.norm() < 1) continue;  // a pole on the axis
      ASSERT_GT((b - a).cross(c - a).dot(out), 0) << skeleton.links()[l].name;
    }
    // Shared weights only near joints; half-half on the joint itself, single far away.
    int shared = 0;
    for (size_t v = 0; v < s.mesh.vertices.size(); ++v) {
      const Eigen::Vector3d p = s.mesh.vertices[v].cast<double>();
      double nearest_joint = 1e9;
      for (size_t l = 1; l < frames.size(); ++l) {
        nearest_joint = std::min(nearest_joint, (p - frames[l].translation()).norm());
      }
      if (nearest_joint > 180) {
        EXPECT_EQ(s.weights[v].size(), 1u) << v;
      }
      shared += s.weights[v].size() > 1;
      EXPECT_GE(s.weights[v][0].second, 0.5f - 1e-6f);
    }
    EXPECT_GT(shared, static_cast<int>(s.mesh.vertices.size()) / 10);
    // The elbow's ring is shared about equally between upper and lower arm.
    const Eigen::Vector3d elbow = frames[kLeftLowerArm].translation();
    for (size_t v = 0; v < s.mesh.vertices.size(); ++v) {
      if ((s.mesh.vertices[v].cast<double>() - elbow).norm() > 39) continue;
      std::map<int, float> w(s.weights[v].begin(), s.weights[v].end());
      EXPECT_NEAR(w[kLeftUpperArm] + w[kLeftLowerArm], 1.0, 1e-5);
      EXPECT_NEAR(w[kLeftLowerArm], 0.5, 0.05) << v;
    }
    // The surface spans the body: feet to the top of the head.
    const Eigen::AlignedBox3f box = Bounds(s.mesh);
    const Endpoints e = skeleton.ComputeEndpoints(skeleton.DefaultPose());
    EXPECT_NEAR(box.max().z(), e(2, kHeadDistal), 1.0);
    EXPECT_LT(box.min().z(), e(2, kLeftLowerLegDistal));
  }
  BodyDimensions d;
  EXPECT_THROW(GenerateSkinnedMesh(KinematicSkeleton(d), 2), std::invalid_argument);
}

// `volume_tolerance`: the relative volume change allowed (clustering cuts corners: a coarse
// tube of 6 sides keeps 83% of a round one's cross-section).
void ExpectGoodDecimation(const SkinnedMesh& in, int target, double volume_tolerance) {
  const SkinnedMesh out = Decimate(in, target);
  const int n = static_cast<int>(out.mesh.triangles.size());
  EXPECT_GE(n, target * 8 / 10);
  EXPECT_LE(n, target * 12 / 10);
  EXPECT_EQ(out.bones.size(), in.bones.size());
  ExpectValidWeights(out);
  EXPECT_FALSE(out.mesh.edges.empty());
  // Closed-ish: few border or non-manifold edges, outward (positive volume, close to the input's).
  const int edges = static_cast<int>(out.mesh.edges.size());
  EXPECT_LE(BorderEdges(out.mesh), std::max(BorderEdges(in.mesh) / 2, edges / 50))
      << BorderEdges(out.mesh) << " of " << edges;
  EXPECT_LE(NonManifoldEdges(out.mesh), edges / 50);
  EXPECT_NEAR(SignedVolume(out.mesh) / SignedVolume(in.mesh), 1.0, volume_tolerance);
  std::cout << "[ info ] " << in.mesh.triangles.size() << " -> " << n << " triangles, volume x"
            << SignedVolume(out.mesh) / SignedVolume(in.mesh) << ", " << BorderEdges(out.mesh)
            << " border and " << NonManifoldEdges(out.mesh) << " non-manifold of " << edges
            << " edges\n";
  const Eigen::AlignedBox3f a = Bounds(in.mesh), b = Bounds(out.mesh);
  EXPECT_LT((a.sizes() - b.sizes()).cwiseAbs().maxCoeff(), 0.1f * a.sizes().maxCoeff());
  // Nothing happens at or above the current count.
  const SkinnedMesh same = Decimate(in, static_cast<int>(in.mesh.triangles.size()));
  EXPECT_EQ(same.mesh.triangles.size(), in.mesh.triangles.size());
}

TEST(Decimate, GeneratedMeshToAThousandTriangles) {
  BodyDimensions d;
  d.ankles = true;
  ExpectGoodDecimation(GenerateSkinnedMesh(KinematicSkeleton(d)), 1000, 0.3);
}

TEST(Decimate, MakeHumanToAThousandTriangles) {
  REQUIRE_MAKEHUMAN(dir);
  ExpectGoodDecimation(LoadSkinnedMesh(dir + "/mesh.obj"), 1000, 0.1);
}

}  // namespace
}  // namespace mocap
