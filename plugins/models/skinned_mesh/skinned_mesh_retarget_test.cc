// Tests of the skinned_mesh plugin's retargeting: the mesh moved onto a subject's dimensions.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "mocap/skeleton.h"
#include "mocap/skinned_mesh.h"
#include "skinned_mesh_test_util.h"

namespace mocap {
namespace {

using skinned_mesh_test::Create;
using skinned_mesh_test::MakeHumanMesh;
using skinned_mesh_test::WalkPose;

// Retargeting to explicit dimensions (the subject's, fitted to a mocap clip): the fitted
// dimensions scaled by 0.8, the arms by 0.6.
Json ScaledDimensions(const BodyDimensions& f, const std::string& path) {
  return {{"mesh", path},
          {"default_pose", "mesh"},
          {"torso_length", 0.8 * f.torso_length},
          {"head_length", 0.8 * f.head_length},
          {"shoulder_half_width", 0.8 * f.shoulder_half_width},
          {"shoulder_height", 0.8 * f.shoulder_height},
          {"hip_half_width", 0.8 * f.hip_half_width},
          {"hip_drop", 0.8 * f.hip_drop},
          {"upper_arm_length", 0.6 * f.upper_arm_length},
          {"lower_arm_length", 0.6 * f.lower_arm_length},
          {"upper_leg_length", 0.8 * f.upper_leg_length},
          {"lower_leg_length", 0.8 * f.lower_leg_length},
          {"foot_length", 0.8 * f.foot_length}};
}

// Vertices weighted at least `min_weight` to `bone` (the low-poly MakeHuman mesh has few
// vertices weighted 100% to one bone).
std::vector<size_t> BoneVertices(const SkinnedMesh& loaded, const std::string& bone,
                                 float min_weight) {
  const int b = loaded.BoneIndex(bone);
  std::vector<size_t> out;
  for (size_t v = 0; v < loaded.weights.size(); ++v) {
    for (const auto& [bb, w] : loaded.weights[v]) {
      if (bb == b && w >= min_weight) out.push_back(v);
    }
  }
  return out;
}

double DistanceToSegment(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                         const Eigen::Vector3d& b) {
  const Eigen::Vector3d d = b - a;
  const double t = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (p - a - t * d).norm();
}

TEST(SkinnedMeshPlugin, RetargetedBonesStartAtTheModelsJoints) {
  REQUIRE_MAKEHUMAN(path);
  const SkinnedMesh loaded = LoadSkinnedMesh(path);
  const auto fitted = Create({{"mesh", path}, {"default_pose", "mesh"}});
  const BodyDimensions& f = dynamic_cast<const SkeletonBodyModel&>(*fitted).dimensions();
  const auto m = Create(ScaledDimensions(f, path));
  ASSERT_NEAR(dynamic_cast<const SkeletonBodyModel&>(*m).dimensions().lower_arm_length,
              0.6 * f.lower_arm_length, 1e-9);
  const State x_rest = m->DefaultPose();
  // X_rest is valid and keeps the fitted rest state's link directions (same angles).
  State reflected = x_rest;
  m->ReflectIntoLimits(&reflected);
  EXPECT_LT((reflected - x_rest).norm(), 1e-9);
  const auto tf = fitted->ForwardKinematics(fitted->DefaultPose());
  const auto tm = m->ForwardKinematics(x_rest);
  for (size_t l = 0; l < tf.size(); ++l) {
    EXPECT_LT((tf[l].linear() - tm[l].linear()).norm(), 1e-9) << m->links()[l].name;
  }
  Mesh rest_fitted, posed;
  fitted->PoseMesh(fitted->DefaultPose(), &rest_fitted);  // = the loaded mesh, placed
  m->PoseMesh(x_rest, &posed);
  const Eigen::Vector3d place = (rest_fitted.vertices[0] - loaded.mesh.vertices[0]).cast<double>();
  const Endpoints e = m->ComputeEndpoints(x_rest);
  // At X_rest every bone is only translated (posed - rest = sum_b w_b shift_b for every vertex):
  // the bones' shifts by least squares over all vertices, exact for pure translations.
  const int nb = static_cast<int>(loaded.bones.size());
  const int nv = static_cast<int>(loaded.weights.size());
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(nv, nb), d(nv, 3);
  for (int v = 0; v < nv; ++v) {
    for (const auto& [bone, weight] : loaded.weights[v]) w(v, bone) += weight;
    d.row(v) = (posed.vertices[v] - rest_fitted.vertices[v]).cast<double>().transpose();
  }
  const Eigen::MatrixXd shifts = w.colPivHouseholderQr().solve(d);
  EXPECT_LT((w * shifts - d).cwiseAbs().maxCoeff(), 1e-2) << "not pure translations at X_rest";
  const std::vector<std::pair<const char*, int>> expected = {
      {"Hips", kTorsoDistal},
      {"Neck", kHeadProximal},
      {"LeftArm", kLeftUpperArmProximal},
      {"LeftForeArm", kLeftLowerArmProximal},
      {"LeftHand", kLeftLowerArmDistal},
      {"RightArm", kRightUpperArmProximal},
      {"RightForeArm", kRightLowerArmProximal},
      {"RightHand", kRightLowerArmDistal},
      {"LeftUpLeg", kLeftUpperLegProximal},
      {"LeftLeg", kLeftLowerLegProximal},
      {"LeftFoot", kLeftLowerLegDistal},
      {"RightUpLeg", kRightUpperLegProximal},
      {"RightLeg", kRightLowerLegProximal},
      {"RightFoot", kRightLowerLegDistal}};
  std::cout << "[ info ] retargeted bone heads vs model joints (mm):";
  for (const auto& [bone, endpoint] : expected) {
    const Eigen::Vector3d move = shifts.row(loaded.BoneIndex(bone)).transpose();
    const Eigen::Vector3d head = loaded.bones[loaded.BoneIndex(bone)].head + place + move;
    const double miss = (head - e.col(endpoint)).norm();
    std::cout << " " << bone << " " << std::round(miss * 100) / 100 << " (moved "
              << std::round(move.norm()) << ")";
    EXPECT_LT(miss, 1.0) << bone << " vs " << EndpointName(endpoint);
  }
  std::cout << "\n";
}

TEST(SkinnedMeshPlugin, RetargetedLimbVerticesStayAroundTheirLinks) {
  REQUIRE_MAKEHUMAN(path);
  const SkinnedMesh loaded = LoadSkinnedMesh(path);
  const auto fitted = Create({{"mesh", path}});
  const BodyDimensions& f = dynamic_cast<const SkeletonBodyModel&>(*fitted).dimensions();
  Json options = ScaledDimensions(f, path);
  options.erase("default_pose");
  const auto m = Create(options);
  std::mt19937 rng(7);
  const std::vector<std::tuple<const char*, int, int>> limbs = {
      {"LeftArm", kLeftUpperArmProximal, kLeftUpperArmDistal},
      {"LeftForeArm", kLeftLowerArmProximal, kLeftLowerArmDistal},
      {"RightArm", kRightUpperArmProximal, kRightUpperArmDistal},
      {"RightForeArm", kRightLowerArmProximal, kRightLowerArmDistal},
      {"LeftUpLeg", kLeftUpperLegProximal, kLeftUpperLegDistal},
      {"LeftLeg", kLeftLowerLegProximal, kLeftLowerLegDistal},
      {"RightUpLeg", kRightUpperLegProximal, kRightUpperLegDistal},
      {"RightLeg", kRightLowerLegProximal, kRightLowerLegDistal}};
  for (int trial = 0; trial < 5; ++trial) {
    // A random valid pose: every angle moved up to 0.6 rad from the default, hinges anywhere.
    State x = m->DefaultPose();
    std::uniform_real_distribution<double> u(-0.6, 0.6), unit(0.0, 1.0);
    for (int k = 3; k < m->StateSize(); ++k) {
      if (m->dof_kinds()[k] == DofKind::kHinge) {
        x[k] = m->lower_limits()[k] + unit(rng) * (m->upper_limits()[k] - m->lower_limits()[k]);
      } else {
        x[k] += u(rng);
      }
    }
    m->ReflectIntoLimits(&x);
    // The mean distance of the vertices weighted >= 80% to `bone` to the segment (a, b) of the
    // model's link, for the retargeted model and, as the reference (the limb's thickness), for
    // the model with the mesh's own dimensions at the same pose.
    auto mean_distance = [&](const BodyModel& model, const char* bone, int a, int b) {
      Mesh posed;
      model.PoseMesh(x, &posed);
      const Endpoints e = model.ComputeEndpoints(x);
      const std::vector<size_t> only = BoneVertices(loaded, bone, 0.8f);
      EXPECT_GE(only.size(), 5u) << bone;
      double mean = 0;
      for (size_t v : only) {
        mean += DistanceToSegment(posed.vertices[v].cast<double>(), e.col(a), e.col(b));
      }
      return mean / std::max<double>(1.0, static_cast<double>(only.size()));
    };
    std::cout << "[ info ] pose " << trial
              << ": mean distance of a bone's vertices to its link, retargeted (own dimensions), "
                 "mm:";
    for (const auto& [bone, a, b] : limbs) {
      const double mean = mean_distance(*m, bone, a, b);
      const double reference = mean_distance(*fitted, bone, a, b);
      std::cout << " " << bone << " " << std::round(mean) << " (" << std::round(reference) << ")";
      EXPECT_LT(mean, reference + 20.0) << bone << " in pose " << trial << ": " << x.transpose();
      if (std::string(bone).find("ForeArm") != std::string::npos) {
        EXPECT_LT(mean, 60.0) << bone << " in pose " << trial << ": " << x.transpose();
      }
    }
    std::cout << "\n";
  }
}

TEST(SkinnedMeshPlugin, TheFittedDimensionsGivenExplicitlyChangeNothing) {
  REQUIRE_MAKEHUMAN(path);
  const auto a = Create({{"mesh", path}, {"default_pose", "mesh"}});
  const BodyDimensions& f = dynamic_cast<const SkeletonBodyModel&>(*a).dimensions();
  Json options = ScaledDimensions(f, path);
  for (auto it = options.begin(); it != options.end(); ++it) {
    if (it.value().is_number()) it.value() = 1.0;
  }
  options["torso_length"] = f.torso_length;
  options["head_length"] = f.head_length;
  options["shoulder_half_width"] = f.shoulder_half_width;
  options["shoulder_height"] = f.shoulder_height;
  options["hip_half_width"] = f.hip_half_width;
  options["hip_drop"] = f.hip_drop;
  options["upper_arm_length"] = f.upper_arm_length;
  options["lower_arm_length"] = f.lower_arm_length;
  options["upper_leg_length"] = f.upper_leg_length;
  options["lower_leg_length"] = f.lower_leg_length;
  options["foot_length"] = f.foot_length;
  const auto b = Create(options);
  EXPECT_EQ(a->DefaultPose(), b->DefaultPose());
  for (const State& x : {a->DefaultPose(), WalkPose(*a)}) {
    Mesh pa, pb;
    a->PoseMesh(x, &pa);
    b->PoseMesh(x, &pb);
    ASSERT_EQ(pa.vertices.size(), pb.vertices.size());
    double worst = 0;
    for (size_t v = 0; v < pa.vertices.size(); ++v) {
      worst = std::max(worst, static_cast<double>((pa.vertices[v] - pb.vertices[v]).norm()));
    }
    EXPECT_LT(worst, 1e-3);
  }
  // Retargeting is continuous: 1 mm more upper arm moves no vertex at X_rest by much more.
  options["upper_arm_length"] = f.upper_arm_length + 1.0;
  const auto c = Create(options);
  Mesh pa, pc;
  a->PoseMesh(a->DefaultPose(), &pa);
  c->PoseMesh(c->DefaultPose(), &pc);
  double worst = 0;
  for (size_t v = 0; v < pa.vertices.size(); ++v) {
    worst = std::max(worst, static_cast<double>((pa.vertices[v] - pc.vertices[v]).norm()));
  }
  std::cout << "[ info ] upper arm +1 mm: largest vertex move at X_rest " << worst << " mm\n";
  EXPECT_GT(worst, 0.5);
  EXPECT_LT(worst, 3.0);
}

}  // namespace
}  // namespace mocap
