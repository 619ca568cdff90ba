#include "mocap/particles.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace mocap {

Eigen::VectorXd AnnealedWeights(const Eigen::VectorXd& costs, double beta) {
  const double m = costs.minCoeff();
  Eigen::VectorXd w = (-(costs.array() - m) * beta).exp();
  return w / w.sum();
}

double SurvivalRate(const Eigen::VectorXd& w) {
  const double s = w.sum(), s2 = w.squaredNorm();
  return s * s / (static_cast<double>(w.size()) * s2);
}

double SolveBeta(const Eigen::VectorXd& costs, double alpha) {
  const Eigen::VectorXd delta = costs.array() - costs.minCoeff();
  if (delta.maxCoeff() <= 0 || !std::isfinite(delta.maxCoeff())) return 0.0;
  auto rate = [&](double beta) {
    const Eigen::ArrayXd e = (-beta * delta.array()).exp();
    return e.sum() * e.sum() / (static_cast<double>(e.size()) * e.square().sum());
  };
  // alpha(beta) decreases from 1 at beta = 0 towards (#minima)/N; grow the bracket until it
  // crosses the target (or the target is unreachable, then the largest beta tried).
  double lo = 0.0, hi = 1.0 / delta.maxCoeff();
  for (int i = 0; i < 200 && rate(hi) > alpha; ++i) {
    lo = hi;
    hi *= 2.0;
  }
  if (rate(hi) > alpha) return hi;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    const double r = rate(mid);
    if (std::fabs(r - alpha) < 1e-5) return mid;
    (r > alpha ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

int DrawIndex(const Eigen::VectorXd& weights, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double r = u(rng) * weights.sum(), acc = 0;
  for (int i = 0; i < weights.size(); ++i) {
    acc += weights[i];
    if (r < acc) return i;
  }
  return static_cast<int>(weights.size()) - 1;
}

void WeightedMeanBlock(const BodyModel& model, const std::vector<State>& samples,
                       const Eigen::VectorXd& w, int offset, int count, State* out) {
  const auto& kinds = model.dof_kinds();
  int heaviest = 0;
  w.maxCoeff(&heaviest);
  for (int d = offset; d < offset + count;) {
    if (kinds[d] == DofKind::kRotation && d + 2 < offset + count &&
        kinds[d + 1] == DofKind::kRotation && kinds[d + 2] == DofKind::kRotation) {
      // Rotation average (Markley et al.): top eigenvector of sum w q q^T.
      auto quat = [&](const State& s) {
        return Eigen::Quaterniond(EulerZXYToMatrix(s[d], s[d + 1], s[d + 2]));
      };
      const Eigen::Quaterniond ref = quat(samples[heaviest]);
      Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
      for (size_t j = 0; j < samples.size(); ++j) {
        Eigen::Quaterniond q = quat(samples[j]);
        if (q.dot(ref) < 0) q.coeffs() *= -1;
        m += w[j] * q.coeffs() * q.coeffs().transpose();
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(m);
      Eigen::Quaterniond mean(es.eigenvectors().col(3));  // coeffs order x, y, z, w
      mean.normalize();
      Eigen::Vector3d e = MatrixToEulerZXY(mean.toRotationMatrix());
      // Keep the Euler triple nearest the heaviest sample's (the wrap of a and c is free).
      for (int k = 0; k < 3; k += 2) {
        while (e[k] - samples[heaviest][d + k] > M_PI) e[k] -= 2 * M_PI;
        while (e[k] - samples[heaviest][d + k] < -M_PI) e[k] += 2 * M_PI;
      }
      out->segment<3>(d) = e;
      d += 3;
    } else {
      double v = 0;
      for (size_t j = 0; j < samples.size(); ++j) v += w[j] * samples[j][d];
      (*out)[d] = v / w.sum();
      ++d;
    }
  }
}

State WeightedMean(const BodyModel& model, const std::vector<State>& samples,
                   const Eigen::VectorXd& weights) {
  State out = samples.front();
  for (const LinkInfo& l : model.links()) {
    WeightedMeanBlock(model, samples, weights, l.dof_offset, l.dof_count, &out);
  }
  model.ReflectIntoLimits(&out);
  return out;
}

Eigen::MatrixXd SampleCovariance(const std::vector<State>& samples, int offset, int count) {
  const int n = static_cast<int>(samples.size());
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(count);
  for (const State& s : samples) mean += s.segment(offset, count);
  mean /= n;
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(count, count);
  for (const State& s : samples) {
    const Eigen::VectorXd d = s.segment(offset, count) - mean;
    cov += d * d.transpose();
  }
  return n > 1 ? Eigen::MatrixXd(cov / (n - 1)) : cov;
}

Eigen::MatrixXd SampleCovariance(const BodyModel& model, const std::vector<State>& samples,
                                 int offset, int count) {
  // Only the full turns whose samples straddle +-pi are unwrapped; every other set is the plain
  // computation, bit for bit.
  std::vector<int> turns;
  for (int d = offset; d < offset + count && !samples.empty(); ++d) {
    if (!model.FullTurn(d)) continue;
    const double ref = samples.front()[d];
    for (const State& s : samples) {
      if (std::fabs(s[d] - ref) > M_PI) {
        turns.push_back(d);
        break;
      }
    }
  }
  if (turns.empty()) return SampleCovariance(samples, offset, count);
  std::vector<State> unwrapped = samples;
  const State& ref = samples.front();
  for (State& s : unwrapped) {
    for (const int d : turns) s[d] = ref[d] + model.Difference(d, s[d], ref[d]);
  }
  return SampleCovariance(unwrapped, offset, count);
}

void Diffuse(const Eigen::MatrixXd& cov, int offset, std::vector<State>* samples,
             std::mt19937_64& rng) {
  // Symmetric square root through the eigen-decomposition: robust to rank deficiency.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(cov);
  const Eigen::MatrixXd a =
      es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::VectorXd z(cov.rows());
  for (State& s : *samples) {
    for (int i = 0; i < z.size(); ++i) z[i] = g(rng);
    s.segment(offset, cov.rows()) += a * z;
  }
}

OrientationKeeper::OrientationKeeper(const BodyModel& model, const std::vector<int>& parents) {
  const auto& links = model.links();
  const auto& kinds = model.dof_kinds();
  order_ = TopologicalOrder(links);
  is_kept_.assign(links.size(), false);
  offset_.assign(links.size(), Eigen::Matrix3d::Identity());
  // T_c = T_p * Offset_c * R_c(X_c): the offset's rotation, read at the default pose.
  const State x0 = model.DefaultPose();
  const std::vector<Eigen::Matrix3d> w = WorldRotations(model, x0);
  for (size_t c = 0; c < links.size(); ++c) {
    const LinkInfo& l = links[c];
    if (l.parent < 0 || std::find(parents.begin(), parents.end(), l.parent) == parents.end() ||
        l.dof_count != 3) {
      continue;
    }
    bool rotation = true;
    for (int d = 0; d < 3; ++d) rotation &= kinds[l.dof_offset + d] == DofKind::kRotation;
    if (!rotation) continue;
    const int o = l.dof_offset;
    offset_[c] =
        w[l.parent].transpose() * w[c] * EulerZXYToMatrix(x0[o], x0[o + 1], x0[o + 2]).transpose();
    is_kept_[c] = true;
    kept_.push_back(static_cast<int>(c));
  }
}

std::vector<Eigen::Matrix3d> OrientationKeeper::WorldRotations(const BodyModel& model,
                                                               const State& x) {
  const std::vector<Eigen::Isometry3d> t = model.ForwardKinematics(x);
  std::vector<Eigen::Matrix3d> w(t.size());
  for (size_t i = 0; i < t.size(); ++i) w[i] = t[i].linear();
  return w;
}

std::vector<Eigen::Matrix3d> OrientationKeeper::ParentFrames(const BodyModel& model,
                                                             const State& x) {
  const std::vector<Eigen::Matrix3d> world = WorldRotations(model, x);
  std::vector<Eigen::Matrix3d> frame(world.size(), Eigen::Matrix3d::Identity());
  for (size_t i = 0; i < world.size(); ++i) {
    const int p = model.links()[i].parent;
    if (p >= 0) frame[i] = world[p];
  }
  return frame;
}

void OrientationKeeper::Keep(const BodyModel& model,
                             const std::vector<Eigen::Matrix3d>& parent_frame, State* x) const {
  if (kept_.empty()) return;
  const auto& links = model.links();
  const std::vector<Eigen::Matrix3d> old = WorldRotations(model, *x);
  std::vector<Eigen::Matrix3d> now(old.size());  // world rotations after the rewrite
  for (const int i : order_) {
    const int p = links[i].parent;
    if (p < 0) {
      now[i] = old[i];
      continue;
    }
    const Eigen::Matrix3d relative = old[p].transpose() * old[i];  // depends on X_i alone
    if (!is_kept_[i]) {
      now[i] = now[p] * relative;
      continue;
    }
    now[i] = parent_frame[i] * relative;
    const int o = links[i].dof_offset;
    Eigen::Vector3d e = MatrixToEulerZXY(offset_[i].transpose() * now[p].transpose() * now[i]);
    for (int k = 0; k < 3; k += 2) {  // the Euler wrap nearest the block's old angles
      while (e[k] - (*x)[o + k] > M_PI) e[k] -= 2 * M_PI;
      while (e[k] - (*x)[o + k] < -M_PI) e[k] += 2 * M_PI;
    }
    x->segment<3>(o) = e;
  }
}

}  // namespace mocap
