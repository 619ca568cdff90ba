// Fixed-lag smoothing of a track (docs/method.md §5e, "Temporal smoothing"): frame t's reported
// state is a Savitzky-Golay fit (a least-squares quadratic) through the tracker's estimates of
// frames t - lag .. t + lag, evaluated at t. A quadratic follows a limb's acceleration, so fast
// motion is not flattened the way an average would flatten it, while the frame-to-frame noise
// of the estimates shrinks (for lag 2 its variance to 17/35). The tracker goes on from its own
// raw estimates; only what is reported is smoothed, lag frames late.
#pragma once

#include <vector>

#include "mocap/body_model.h"
#include "mocap/config.h"

namespace mocap {

struct SmoothingOptions {
  int lag = 0;  // frames on each side; 0: off
};

// Reads a `smoothing` block {"lag": L} (a null node: off); errors name the JSON path.
SmoothingOptions ReadSmoothingOptions(const ConfigNode& block);

// The quadratic Savitzky-Golay weights for the 2 h + 1 frames t - h .. t + h (they sum to 1).
std::vector<double> SavitzkyGolayWeights(int h);

// Frame i of `track` smoothed over i - lag .. i + lag, the window shrunk symmetrically where the
// track ends (at the first and last frame the raw state). Rotations are taken relative to frame
// i's, wrapped to (-pi, pi], so that an angle crossing +-pi is not averaged across the circle;
// the result is put into the model's limits (full turns wrapped, the rest clamped).
State SmoothedState(const BodyModel& model, const std::vector<State>& track, int i, int lag);

}  // namespace mocap
