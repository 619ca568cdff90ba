// Overlay pictures of a tracked frame.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "mocap/body_model.h"
#include "mocap/likelihood.h"
#include "mocap/sequence.h"

namespace mocap {

// The colour (BGR) each link is drawn in, in the overlays and `mocap pose` alike.
cv::Scalar LinkColour(int link);

// Writes PATH (PNG, atomically): every camera of `frame`, tiled two across, with the background
// darkened (the likelihood's foreground stands out), the observed edge fragments in black, the
// estimate's contour fragments coloured by link, and the true endpoints (when given) as white
// circles.
void WriteOverlay(const std::string& path, const SequenceReader& seq, int frame,
                  const BodyModel& model, const State& estimate, const Endpoints* truth,
                  const Likelihood& likelihood);

}  // namespace mocap
