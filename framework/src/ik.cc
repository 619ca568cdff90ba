#include "mocap/ik.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace mocap {
namespace {

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }

double Median(std::vector<double> v) {
  const size_t n = v.size();
  std::nth_element(v.begin(), v.begin() + n / 2, v.end());
  const double upper = v[n / 2];
  if (n % 2 == 1) return upper;
  return 0.5 * (upper + *std::max_element(v.begin(), v.begin() + n / 2));
}

// The torso frame of a set of endpoints: origin at the pelvis, z towards the neck, x along the
// left-to-right hip line made orthogonal to z, y = z x x (forward). False when degenerate.
bool TorsoFrame(const Endpoints& e, Eigen::Matrix3d* r) {
  const Eigen::Vector3d up = e.col(kTorsoProximal) - e.col(kTorsoDistal);
  const Eigen::Vector3d hips = e.col(kRightUpperLegProximal) - e.col(kLeftUpperLegProximal);
  if (!Finite(up) || !Finite(hips) || up.norm() < 1e-6) return false;
  const Eigen::Vector3d z = up.normalized();
  const Eigen::Vector3d side = hips - z * z.dot(hips);
  if (side.norm() < 1e-6) return false;
  const Eigen::Vector3d x = side.normalized();
  r->col(0) = x;
  r->col(1) = z.cross(x);
  r->col(2) = z;
  return true;
}

// Clamps every bounded coordinate into its limits (Ceres needs a feasible start).
void ClampIntoLimits(const BodyModel& model, State* x) {
  for (int i = 0; i < x->size(); ++i) {
    if (model.FullTurn(i)) continue;
    (*x)[i] = std::min(model.upper_limits()[i], std::max(model.lower_limits()[i], (*x)[i]));
  }
}

// Residuals of FitState: 3 per endpoint (mm), then one prior term per coordinate.
class EndpointCost {
 public:
  EndpointCost(const BodyModel& model, const Endpoints& target, const State& prior,
               const Eigen::VectorXd& prior_weight)
      : model_(model), target_(target), prior_(prior), prior_weight_(prior_weight) {}

  bool operator()(double const* const* parameters, double* residuals) const {
    const int n = static_cast<int>(prior_.size());
    const State x = Eigen::Map<const Eigen::VectorXd>(parameters[0], n);
    const Endpoints e = model_.ComputeEndpoints(x);
    for (int i = 0; i < kNumEndpoints; ++i) {
      for (int k = 0; k < 3; ++k) {
        const double t = target_(k, i);
        // Missing targets (NaN) contribute nothing; a model without the endpoint neither.
        residuals[3 * i + k] = std::isfinite(t) && std::isfinite(e(k, i)) ? e(k, i) - t : 0.0;
      }
    }
    double* prior = residuals + 3 * kNumEndpoints;
    for (int j = 0; j < n; ++j) prior[j] = prior_weight_[j] * (x[j] - prior_[j]);
    return true;
  }

 private:
  const BodyModel& model_;
  const Endpoints& target_;
  const State& prior_;
  const Eigen::VectorXd& prior_weight_;
};

void Score(const BodyModel& model, const Endpoints& target, IkResult* result) {
  const Endpoints e = model.ComputeEndpoints(result->state);
  double sum = 0, max = 0;
  int count = 0;
  for (int i = 0; i < kNumEndpoints; ++i) {
    if (!Finite(target.col(i)) || !Finite(e.col(i))) continue;
    const double d = (e.col(i) - target.col(i)).norm();
    sum += d * d;
    max = std::max(max, d);
    ++count;
  }
  result->rms_mm = count > 0 ? std::sqrt(sum / count) : 0.0;
  result->max_mm = max;
}

// The root's 6 DOF must be (tx, ty, tz, a, b, c) with Euler ZXY (body_model.h, skeleton.h).
int RootOffset(const BodyModel& model) {
  const LinkInfo& root = model.links().at(0);
  if (root.dof_count != 6 || model.dof_kinds()[root.dof_offset] != DofKind::kTranslation) {
    throw std::invalid_argument("FitSequence: the root link needs 6 DOF (translation, rotation)");
  }
  return root.dof_offset;
}

// `guess` with the root moved onto the target's pelvis and turned into the target's torso frame,
// which fixes the yaw from the hip line (the model's hip line is its +x at zero rotation).
State Align(const BodyModel& model, const Endpoints& target, const State& guess) {
  State x = guess;
  const int root = RootOffset(model);
  if (Finite(target.col(kTorsoDistal))) x.segment<3>(root) = target.col(kTorsoDistal);
  Eigen::Matrix3d r;
  if (TorsoFrame(target, &r)) x.segment<3>(root + 3) = MatrixToEulerZXY(r);
  ClampIntoLimits(model, &x);
  return x;
}

// Solves from `starts` and keeps the best (lowest rms) into *best.
void SolveFromStarts(const BodyModel& model, const Endpoints& target,
                     const std::vector<State>& starts, const IkOptions& options, IkResult* best) {
  for (const State& start : starts) {
    IkResult r = FitState(model, target, start, options);
    if (r.rms_mm < best->rms_mm) *best = r;
  }
}

// Random starts around `center`: limb angles spread widely, the root's orientation a little.
std::vector<State> RandomStarts(const BodyModel& model, const State& center, int count,
                                std::mt19937* rng) {
  const int root = RootOffset(model);
  std::normal_distribution<double> limb(0.0, 0.7), torso(0.0, 0.15);
  std::vector<State> starts;
  for (int s = 0; s < count; ++s) {
    State x = center;
    for (int i = 0; i < x.size(); ++i) {
      if (i < root + 3 && i >= root) continue;  // the translation is known from the pelvis
      x[i] += i < root + 6 ? torso(*rng) : limb(*rng);
    }
    model.ReflectIntoLimits(&x);
    starts.push_back(x);
  }
  return starts;
}

}  // namespace

BodyDimensions FitDimensions(const std::vector<Endpoints>& frames, const BodyDimensions& base) {
  enum {
    kTorsoLen,
    kHeadLen,
    kShoulderW,
    kShoulderH,
    kHipW,
    kHipDrop,
    kUpperArm,
    kLowerArm,
    kUpperLeg,
    kLowerLeg,
    kCount
  };
  std::vector<std::vector<double>> m(kCount);
  auto add = [&](int which, double v) {
    if (std::isfinite(v)) m[which].push_back(v);
  };
  for (const Endpoints& e : frames) {
    add(kTorsoLen, (e.col(kTorsoProximal) - e.col(kTorsoDistal)).norm());
    add(kHeadLen, (e.col(kHeadDistal) - e.col(kHeadProximal)).norm());
    // Limbs: the joint between two segments is the mean of the two endpoints that meet there
    // (equal in clips, slightly apart in HumanEva's marker data). The model is symmetric, so
    // each frame contributes the mean of both sides.
    auto limb_lengths = [&](int p, double* upper, double* lower) {
      const Eigen::Vector3d middle = 0.5 * (e.col(p + 1) + e.col(p + 2));
      *upper = (middle - e.col(p)).norm();
      *lower = (e.col(p + 3) - middle).norm();
    };
    double lu, ll, ru, rl;
    limb_lengths(kLeftUpperArmProximal, &lu, &ll);
    limb_lengths(kRightUpperArmProximal, &ru, &rl);
    add(kUpperArm, 0.5 * (lu + ru));
    add(kLowerArm, 0.5 * (ll + rl));
    limb_lengths(kLeftUpperLegProximal, &lu, &ll);
    limb_lengths(kRightUpperLegProximal, &ru, &rl);
    add(kUpperLeg, 0.5 * (lu + ru));
    add(kLowerLeg, 0.5 * (ll + rl));
    Eigen::Matrix3d r;
    if (!TorsoFrame(e, &r)) continue;
    auto local = [&](int endpoint) -> Eigen::Vector3d {
      return r.transpose() * (e.col(endpoint) - e.col(kTorsoDistal));
    };
    const Eigen::Vector3d sl = local(kLeftUpperArmProximal), sr = local(kRightUpperArmProximal);
    const Eigen::Vector3d hl = local(kLeftUpperLegProximal), hr = local(kRightUpperLegProximal);
    add(kShoulderW, 0.5 * (sr.x() - sl.x()));
    add(kShoulderH, 0.5 * (sl.z() + sr.z()));
    add(kHipW, 0.5 * (hr.x() - hl.x()));
    add(kHipDrop, -0.5 * (hl.z() + hr.z()));
  }
  BodyDimensions d = base;
  double* fields[kCount] = {&d.torso_length,     &d.head_length,      &d.shoulder_half_width,
                            &d.shoulder_height,  &d.hip_half_width,   &d.hip_drop,
                            &d.upper_arm_length, &d.lower_arm_length, &d.upper_leg_length,
                            &d.lower_leg_length};
  for (int k = 0; k < kCount; ++k) {
    if (!m[k].empty()) *fields[k] = Median(m[k]);
  }
  // The hip line defines the torso frame's +x as the subject's right, so only the shoulders can
  // come out mirrored: that means the left and right arm endpoints are swapped.
  if (d.shoulder_half_width <= 0) {
    throw std::invalid_argument(
        "FitDimensions: the left shoulder is right of the right one (swapped endpoints?)");
  }
  return d;
}

IkResult FitState(const BodyModel& model, const Endpoints& target, const State& initial,
                  const IkOptions& options) {
  const int n = model.StateSize();
  if (initial.size() != n) {
    throw std::invalid_argument("FitState: initial state has " + std::to_string(initial.size()) +
                                " coordinates, the model " + std::to_string(n));
  }
  State start = initial;
  ClampIntoLimits(model, &start);
  Eigen::VectorXd prior_weight(n);
  for (int i = 0; i < n; ++i) {
    prior_weight[i] = model.dof_kinds()[i] == DofKind::kTranslation
                          ? options.translation_prior
                          : options.angle_prior_mm_per_rad;
  }
  State x = start;
  ceres::Problem problem;
  auto* cost = new ceres::DynamicNumericDiffCostFunction<EndpointCost, ceres::CENTRAL>(
      new EndpointCost(model, target, start, prior_weight));
  cost->AddParameterBlock(n);
  cost->SetNumResiduals(3 * kNumEndpoints + n);
  problem.AddResidualBlock(cost, nullptr, x.data());
  for (int i = 0; i < n; ++i) {
    // Full-turn angles stay unbounded: a bound at +-pi would stop a yaw that should wrap.
    if (model.FullTurn(i)) continue;
    problem.SetParameterLowerBound(x.data(), i, model.lower_limits()[i]);
    problem.SetParameterUpperBound(x.data(), i, model.upper_limits()[i]);
  }
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = options.max_iterations;
  solver.function_tolerance = 1e-12;
  solver.parameter_tolerance = 1e-12;
  solver.gradient_tolerance = 1e-14;
  solver.logging_type = ceres::SILENT;
  solver.minimizer_progress_to_stdout = false;
  solver.num_threads = 1;  // callers parallelise over sequences if at all
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);

  IkResult result;
  result.state = x;
  model.ReflectIntoLimits(&result.state);  // wraps the full-turn angles into range
  Score(model, target, &result);
  return result;
}

std::vector<IkResult> FitSequence(const BodyModel& model, const std::vector<Endpoints>& frames,
                                  const State& first_guess, const IkOptions& options) {
  const int root = RootOffset(model);
  std::mt19937 rng(options.seed);
  std::vector<IkResult> results;
  results.reserve(frames.size());
  for (size_t t = 0; t < frames.size(); ++t) {
    const Endpoints& target = frames[t];
    IkResult best;
    best.rms_mm = std::numeric_limits<double>::infinity();
    if (t == 0) {
      const State aligned = Align(model, target, first_guess);
      SolveFromStarts(model, target, {aligned}, options, &best);
      if (best.rms_mm > options.restart_rms_mm) {
        // Other limb configurations: the model's neutral pose, all limbs straight, and random.
        std::vector<State> starts = {Align(model, target, model.DefaultPose()),
                                     Align(model, target, State::Zero(model.StateSize()))};
        for (const State& s : RandomStarts(model, aligned, options.restarts, &rng)) {
          starts.push_back(s);
        }
        SolveFromStarts(model, target, starts, options, &best);
      }
    } else {
      const IkResult& previous = results.back();
      State start = previous.state;
      const Eigen::Vector3d moved = target.col(kTorsoDistal) - frames[t - 1].col(kTorsoDistal);
      if (Finite(moved)) start.segment<3>(root) += moved;
      SolveFromStarts(model, target, {start}, options, &best);
      // A jump of the residual means the previous solution led into a wrong local minimum (for
      // instance a limb passing through a singular configuration): try other starts.
      if (best.rms_mm > options.restart_rms_mm && best.rms_mm > 2 * previous.rms_mm) {
        std::vector<State> starts = {Align(model, target, previous.state)};
        for (const State& s : RandomStarts(model, starts[0], options.restarts, &rng)) {
          starts.push_back(s);
        }
        SolveFromStarts(model, target, starts, options, &best);
      }
    }
    results.push_back(best);
  }
  return results;
}

}  // namespace mocap
