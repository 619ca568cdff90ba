#include "mocap/smoothing.h"

#include <algorithm>
#include <cmath>

namespace mocap {

SmoothingOptions ReadSmoothingOptions(const ConfigNode& block) {
  ConfigReader r(block);
  SmoothingOptions o;
  o.lag = r.Int("lag", o.lag, 0, 30);
  r.Finish();
  return o;
}

// Least-squares quadratic over k = -h..h, evaluated at 0:
//   w_k = (3 (3h^2 + 3h - 1) - 15 k^2) / ((2h + 1)(4h^2 + 4h - 3)).
// h = 1 gives (0, 1, 0): a parabola passes through any three points.
std::vector<double> SavitzkyGolayWeights(int h) {
  if (h <= 0) return {1.0};
  const double hh = h;
  const double den = (2 * hh + 1) * (4 * hh * hh + 4 * hh - 3);
  std::vector<double> w;
  for (int k = -h; k <= h; ++k) w.push_back((3 * (3 * hh * hh + 3 * hh - 1) - 15.0 * k * k) / den);
  return w;
}

State SmoothedState(const BodyModel& model, const std::vector<State>& track, int i, int lag) {
  const int n = static_cast<int>(track.size());
  const int h = std::min({lag, i, n - 1 - i});
  if (h <= 1) return track[i];
  const std::vector<double> w = SavitzkyGolayWeights(h);
  const State& centre = track[i];
  State x = State::Zero(centre.size());
  for (int k = -h; k <= h; ++k) {
    const State& s = track[i + k];
    for (int d = 0; d < x.size(); ++d) {
      // Angles relative to frame i's own, so that a heading is not averaged across +-pi.
      const double v = model.dof_kinds()[d] == DofKind::kTranslation
                           ? s[d]
                           : centre[d] + model.Difference(d, s[d], centre[d]);
      x[d] += w[k + h] * v;
    }
  }
  // Into the limits: clamped (the weights at the window's ends are negative, so a limb held at its
  // limit can overshoot it), except a full turn, which ReflectIntoLimits wraps (and leaves the
  // clamped coordinates as they are).
  const Eigen::VectorXd &lo = model.lower_limits(), &hi = model.upper_limits();
  for (int d = 0; d < x.size(); ++d) {
    if (!model.FullTurn(d)) x[d] = std::clamp(x[d], lo[d], hi[d]);
  }
  model.ReflectIntoLimits(&x);
  return x;
}

}  // namespace mocap
