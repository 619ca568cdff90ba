#include "mocap/skeleton.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace mocap {
namespace {

constexpr double kDeg = M_PI / 180.0;

}  // namespace

void BodyDimensions::Read(ConfigReader* r) {
  torso_length = r->Double("torso_length", torso_length, 100, 1500);
  head_length = r->Double("head_length", head_length, 50, 600);
  shoulder_half_width = r->Double("shoulder_half_width", shoulder_half_width, 50, 600);
  shoulder_height = r->Double("shoulder_height", shoulder_height, 50, 1500);
  hip_half_width = r->Double("hip_half_width", hip_half_width, 20, 400);
  hip_drop = r->Double("hip_drop", hip_drop, -200, 300);
  upper_arm_length = r->Double("upper_arm_length", upper_arm_length, 50, 800);
  lower_arm_length = r->Double("lower_arm_length", lower_arm_length, 50, 800);
  upper_leg_length = r->Double("upper_leg_length", upper_leg_length, 50, 1000);
  lower_leg_length = r->Double("lower_leg_length", lower_leg_length, 50, 1000);
  foot_length = r->Double("foot_length", foot_length, 30, 500);
  ankles = r->Bool("ankles", ankles);
  chest = r->Bool("chest", chest);
  chest_height = r->Double("chest_height", chest_height, 20, 1400);
}

Json BodyDimensions::MeasuredToJson() const {
  return {{"torso_length", torso_length},
          {"head_length", head_length},
          {"shoulder_half_width", shoulder_half_width},
          {"shoulder_height", shoulder_height},
          {"hip_half_width", hip_half_width},
          {"hip_drop", hip_drop},
          {"upper_arm_length", upper_arm_length},
          {"lower_arm_length", lower_arm_length},
          {"upper_leg_length", upper_leg_length},
          {"lower_leg_length", lower_leg_length}};
}

SkeletonBodyModel::SkeletonBodyModel(const BodyDimensions& d) : dims_(d) {
  if (d.chest && !(d.chest_height > 0 && d.chest_height < d.torso_length)) {
    throw std::invalid_argument("skeleton: chest_height (" + std::to_string(d.chest_height) +
                                " mm) must lie between the pelvis and the neck (torso_length " +
                                std::to_string(d.torso_length) + " mm)");
  }
  struct Def {
    const char* name;
    int parent;
    int dofs;
    Eigen::Vector3d offset;
    Eigen::Vector3d hinge_axis;
  };
  const Eigen::Vector3d none = Eigen::Vector3d::Zero();
  std::vector<Def> defs = {
      {"torso", -1, 6, none, none},
      {"head", kTorso, 3, {0, 0, d.torso_length}, none},
      {"left_upper_arm", kTorso, 3, {-d.shoulder_half_width, 0, d.shoulder_height}, none},
      {"left_lower_arm", kLeftUpperArm, 1, {0, 0, -d.upper_arm_length}, {1, 0, 0}},
      {"right_upper_arm", kTorso, 3, {d.shoulder_half_width, 0, d.shoulder_height}, none},
      {"right_lower_arm", kRightUpperArm, 1, {0, 0, -d.upper_arm_length}, {1, 0, 0}},
      {"left_upper_leg", kTorso, 3, {-d.hip_half_width, 0, -d.hip_drop}, none},
      {"left_lower_leg", kLeftUpperLeg, 1, {0, 0, -d.upper_leg_length}, {-1, 0, 0}},
      {"right_upper_leg", kTorso, 3, {d.hip_half_width, 0, -d.hip_drop}, none},
      {"right_lower_leg", kRightUpperLeg, 1, {0, 0, -d.upper_leg_length}, {-1, 0, 0}},
  };
  if (d.ankles) {
    defs.push_back({"left_foot", kLeftLowerLeg, 1, {0, 0, -d.lower_leg_length}, {1, 0, 0}});
    defs.push_back({"right_foot", kRightLowerLeg, 1, {0, 0, -d.lower_leg_length}, {1, 0, 0}});
  }
  if (d.chest) {
    // Appended, so that the other links keep their indices; the head and the arms move onto it
    // with their offsets taken from the spine joint.
    chest_link_ = static_cast<int>(defs.size());
    defs.push_back({"chest", kTorso, 3, {0, 0, d.chest_height}, none});
    for (int l : {kHead, kLeftUpperArm, kRightUpperArm}) {
      defs[l].parent = chest_link_;
      defs[l].offset.z() -= d.chest_height;
    }
  }
  // Joint limits (docs/method.md §1, degrees). 3-DOF blocks are (a: about z, b: about x, c: about
  // y).
  auto limits3 = [&](int link) -> std::pair<Eigen::Vector3d, Eigen::Vector3d> {
    if (link == kHead) {
      return {Eigen::Vector3d::Constant(-60 * kDeg), Eigen::Vector3d::Constant(60 * kDeg)};
    }
    if (link == kLeftUpperArm || link == kRightUpperArm) {
      return {{-M_PI, -M_PI / 2, -M_PI}, {M_PI, M_PI / 2, M_PI}};
    }
    if (link == chest_link_) {  // twist; bend forward (b < 0) or back; bend sideways
      return {{-40 * kDeg, -45 * kDeg, -30 * kDeg}, {40 * kDeg, 30 * kDeg, 30 * kDeg}};
    }
    // hips: twist, flexion, abduction
    return {{-45 * kDeg, -30 * kDeg, -45 * kDeg}, {45 * kDeg, 120 * kDeg, 45 * kDeg}};
  };
  int offset = 0;
  std::vector<double> lo, hi;
  for (size_t i = 0; i < defs.size(); ++i) {
    const Def& def = defs[i];
    links_.push_back({def.name, def.parent, offset, def.dofs});
    joints_.push_back({def.offset, def.hinge_axis});
    if (def.dofs == 6) {
      for (int k = 0; k < 3; ++k) kinds_.push_back(DofKind::kTranslation);
      for (int k = 0; k < 3; ++k) kinds_.push_back(DofKind::kRotation);
      lo.insert(lo.end(), {-1e5, -1e5, -1e5, -M_PI, -70 * kDeg, -70 * kDeg});
      hi.insert(hi.end(), {1e5, 1e5, 1e5, M_PI, 70 * kDeg, 70 * kDeg});
    } else if (def.dofs == 3) {
      for (int k = 0; k < 3; ++k) kinds_.push_back(DofKind::kRotation);
      auto [l3, h3] = limits3(static_cast<int>(i));
      lo.insert(lo.end(), l3.data(), l3.data() + 3);
      hi.insert(hi.end(), h3.data(), h3.data() + 3);
    } else {
      kinds_.push_back(DofKind::kHinge);
      const bool foot = i == kLeftFoot || i == kRightFoot;
      lo.push_back(foot ? -30 * kDeg : 0.0);
      hi.push_back(foot ? 45 * kDeg : 150 * kDeg);
    }
    offset += def.dofs;
  }
  state_size_ = offset;
  order_ = TopologicalOrder(links_);
  lower_ = Eigen::Map<Eigen::VectorXd>(lo.data(), lo.size());
  upper_ = Eigen::Map<Eigen::VectorXd>(hi.data(), hi.size());
}

SkeletonBodyModel::~SkeletonBodyModel() = default;
KinematicSkeleton::~KinematicSkeleton() = default;

State SkeletonBodyModel::DefaultPose() const {
  State x = State::Zero(state_size_);
  x[2] = dims_.hip_drop + dims_.upper_leg_length + dims_.lower_leg_length +
         (dims_.ankles ? 60.0 : 0.0);
  // Arms slightly away from the body and bent, so that the limbs do not touch the torso.
  x[links_[kLeftUpperArm].dof_offset + 2] = 0.15;  // Ry(c) (0,0,-1) = (-sin c, 0, -cos c)
  x[links_[kRightUpperArm].dof_offset + 2] = -0.15;
  x[links_[kLeftLowerArm].dof_offset] = 0.2;
  x[links_[kRightLowerArm].dof_offset] = 0.2;
  x[links_[kLeftLowerLeg].dof_offset] = 0.05;
  x[links_[kRightLowerLeg].dof_offset] = 0.05;
  return x;
}

std::vector<Eigen::Isometry3d> SkeletonBodyModel::ForwardKinematics(const State& x) const {
  std::vector<Eigen::Isometry3d> t(links_.size());
  for (const int i : order_) {
    const LinkInfo& l = links_[i];
    const double* q = x.data() + l.dof_offset;
    Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
    if (l.dof_count == 6) {
      local.translation() = Eigen::Vector3d(q[0], q[1], q[2]);
      local.linear() = EulerZXYToMatrix(q[3], q[4], q[5]);
    } else if (l.dof_count == 3) {
      local.translation() = joints_[i].offset;
      local.linear() = EulerZXYToMatrix(q[0], q[1], q[2]);
    } else {
      local.translation() = joints_[i].offset;
      local.linear() = Eigen::AngleAxisd(q[0], joints_[i].hinge_axis).toRotationMatrix();
    }
    t[i] = l.parent < 0 ? local : t[l.parent] * local;
  }
  return t;
}

double SkeletonBodyModel::LinkLength(int link) const {
  if (link == chest_link_) return dims_.torso_length - dims_.chest_height;
  switch (link) {
    case kTorso:
      return chest_link_ >= 0 ? dims_.chest_height : dims_.torso_length;
    case kHead:
      return dims_.head_length;
    case kLeftUpperArm:
    case kRightUpperArm:
      return dims_.upper_arm_length;
    case kLeftLowerArm:
    case kRightLowerArm:
      return dims_.lower_arm_length;
    case kLeftUpperLeg:
    case kRightUpperLeg:
      return dims_.upper_leg_length;
    case kLeftLowerLeg:
    case kRightLowerLeg:
      return dims_.lower_leg_length;
    default:
      return dims_.foot_length;
  }
}

Eigen::Vector3d SkeletonBodyModel::LinkAxis(int link) const {
  if (link == kTorso || link == kHead || link == chest_link_) return Eigen::Vector3d::UnitZ();
  if (link == kLeftFoot || link == kRightFoot) return Eigen::Vector3d::UnitY();
  return -Eigen::Vector3d::UnitZ();
}

int SkeletonBodyModel::EndpointLink(int e) const {
  static const int kLinks[kNumEndpoints] = {
      kTorso,         kTorso,         kHead,          kHead,          kLeftUpperArm,
      kLeftUpperArm,  kLeftLowerArm,  kLeftLowerArm,  kRightUpperArm, kRightUpperArm,
      kRightLowerArm, kRightLowerArm, kLeftUpperLeg,  kLeftUpperLeg,  kLeftLowerLeg,
      kLeftLowerLeg,  kRightUpperLeg, kRightUpperLeg, kRightLowerLeg, kRightLowerLeg};
  if (e == kTorsoProximal) return upper_body_link();  // the neck
  return kLinks[e];
}

Eigen::Vector3d SkeletonBodyModel::EndpointLocal(int e) const {
  const int link = EndpointLink(e);
  // HumanEva: torso proximal = neck, the end of the torso or of the chest.
  if (e == kTorsoProximal) return {0, 0, LinkLength(link)};
  if (e == kTorsoDistal) return Eigen::Vector3d::Zero();  // pelvis
  const bool proximal = (e % 2) == 0;
  return proximal ? Eigen::Vector3d::Zero() : Eigen::Vector3d(LinkAxis(link) * LinkLength(link));
}

Endpoints SkeletonBodyModel::ComputeEndpoints(const State& x) const {
  const auto t = ForwardKinematics(x);
  Endpoints e;
  for (int i = 0; i < kNumEndpoints; ++i) e.col(i) = t[EndpointLink(i)] * EndpointLocal(i);
  return e;
}

TubeRing InterpolateTubeRing(const std::vector<TubeRing>& rings, double t) {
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

std::vector<TubeRing> CutTubeRings(const std::vector<TubeRing>& rings, double split, bool upper) {
  const TubeRing cut = InterpolateTubeRing(rings, split);
  std::vector<TubeRing> out;
  if (upper) out.push_back({0, cut.rx, cut.ry});
  for (const TubeRing& r : rings) {
    if (!upper && r.t < split) out.push_back({r.t / split, r.rx, r.ry});
    if (upper && r.t > split) out.push_back({(r.t - split) / (1 - split), r.rx, r.ry});
  }
  if (!upper) out.push_back({1, cut.rx, cut.ry});
  return out;
}

namespace {

// Whether `model` has a chest and `size` is its state without the chest's block.
bool IsStraightSpineState(const BodyModel& model, int size) {
  const auto* skeleton = dynamic_cast<const SkeletonBodyModel*>(&model);
  return skeleton != nullptr && skeleton->chest_link() >= 0 && size + 3 == model.StateSize();
}

}  // namespace

State StateForModel(const BodyModel& model, const State& x) {
  if (!IsStraightSpineState(model, static_cast<int>(x.size()))) return x;
  State lifted = State::Zero(model.StateSize());
  lifted.head(x.size()) = x;  // the chest's block is the state's last
  return lifted;
}

bool StateFitsModel(const BodyModel& model, int size) {
  return size == model.StateSize() || IsStraightSpineState(model, size);
}

}  // namespace mocap
