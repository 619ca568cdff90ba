// How well a pose fits the images, without ground truth: what a run on a recording records per
// frame instead of (or beside) the error against the truth.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/camera.h"

namespace mocap {

// Per camera, the intersection over union |S & F| / |S | F| of the model's silhouette S (the posed
// mesh rasterised at 1 / scale_down of the image size) and the observed foreground F (CV_8U,
// nonzero on the person, the camera's size; resized the same way). 1 when both are empty.
std::vector<double> SilhouetteOverlap(const BodyModel& model, const State& x,
                                      const std::vector<Camera>& cameras,
                                      const std::vector<cv::Mat>& foregrounds, int scale_down = 2);

}  // namespace mocap
