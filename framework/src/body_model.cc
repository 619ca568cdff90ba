#include "mocap/body_model.h"

#include <cmath>

namespace mocap {

BodyModel::~BodyModel() = default;

const char* EndpointName(int endpoint) {
  static const char* kNames[kNumEndpoints] = {
      "torsoProximal",     "torsoDistal",     "headProximal",      "headDistal",
      "upperLArmProximal", "upperLArmDistal", "lowerLArmProximal", "lowerLArmDistal",
      "upperRArmProximal", "upperRArmDistal", "lowerRArmProximal", "lowerRArmDistal",
      "upperLLegProximal", "upperLLegDistal", "lowerLLegProximal", "lowerLLegDistal",
      "upperRLegProximal", "upperRLegDistal", "lowerRLegProximal", "lowerRLegDistal"};
  return endpoint >= 0 && endpoint < kNumEndpoints ? kNames[endpoint] : "?";
}

int BodyModel::LinkIndex(const std::string& name) const {
  const auto& l = links();
  for (size_t i = 0; i < l.size(); ++i) {
    if (l[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

void BodyModel::ReflectIntoLimits(State* x) const {
  const Eigen::VectorXd& lo = lower_limits();
  const Eigen::VectorXd& hi = upper_limits();
  for (int i = 0; i < x->size(); ++i) {
    double& v = (*x)[i];
    const double range = hi[i] - lo[i];
    if (range <= 0) {
      v = lo[i];
      continue;
    }
    // A full turn of an angle wraps instead of reflecting: +pi and -pi are the same rotation.
    if (FullTurn(i)) {
      v = lo[i] + std::fmod(std::fmod(v - lo[i], range) + range, range);
      continue;
    }
    // Mirror at the bounds; the period 2*range handles values beyond one reflection.
    double t = std::fmod(v - lo[i], 2 * range);
    if (t < 0) t += 2 * range;
    v = t <= range ? lo[i] + t : hi[i] - (t - range);
  }
}

bool BodyModel::FullTurn(int d) const {
  return dof_kinds()[d] != DofKind::kTranslation &&
         upper_limits()[d] - lower_limits()[d] >= 2 * M_PI - 1e-9;
}

double BodyModel::Difference(int d, double a, double b) const {
  return FullTurn(d) ? std::remainder(a - b, 2 * M_PI) : a - b;
}

std::vector<int> TopologicalOrder(const std::vector<LinkInfo>& links) {
  std::vector<int> order;
  if (links.empty()) return order;
  order.push_back(0);
  for (size_t k = 0; k < order.size(); ++k) {
    for (size_t c = 0; c < links.size(); ++c) {
      if (links[c].parent == order[k]) order.push_back(static_cast<int>(c));
    }
  }
  return order;
}

Eigen::Matrix3d EulerZXYToMatrix(double a, double b, double c) {
  return (Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(b, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(c, Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

Eigen::Vector3d MatrixToEulerZXY(const Eigen::Matrix3d& r) {
  // R = Rz(a) Rx(b) Ry(c):  r(2,1) = sin b,  r(0,1) = -sin a cos b,  r(1,1) = cos a cos b,
  //                         r(2,0) = -cos b sin c,  r(2,2) = cos b cos c.
  const double b = std::asin(std::max(-1.0, std::min(1.0, r(2, 1))));
  const double a = std::atan2(-r(0, 1), r(1, 1));
  const double c = std::atan2(-r(2, 0), r(2, 2));
  return {a, b, c};
}

}  // namespace mocap
