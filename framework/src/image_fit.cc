#include "mocap/image_fit.h"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "mocap/render.h"

namespace mocap {

std::vector<double> SilhouetteOverlap(const BodyModel& model, const State& x,
                                      const std::vector<Camera>& cameras,
                                      const std::vector<cv::Mat>& foregrounds, int scale_down) {
  if (cameras.size() != foregrounds.size()) {
    throw std::invalid_argument("SilhouetteOverlap: one foreground per camera");
  }
  Mesh mesh;
  model.PoseMesh(x, &mesh);
  RasterOptions options;
  options.scale_down = scale_down;
  std::vector<double> out;
  for (size_t c = 0; c < cameras.size(); ++c) {
    const RenderBuffers r = RasterizeMesh(mesh, cameras[c], options);
    cv::Mat model_mask = r.depth < INFINITY;  // 255 where a triangle was drawn
    cv::Mat observed;
    cv::resize(foregrounds[c], observed, model_mask.size(), 0, 0, cv::INTER_NEAREST);
    observed = observed != 0;
    const double both = cv::countNonZero(model_mask & observed);
    const double either = cv::countNonZero(model_mask | observed);
    out.push_back(either == 0 ? 1.0 : both / either);
  }
  return out;
}

}  // namespace mocap
