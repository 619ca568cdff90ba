// Per-frame, per-camera image features: foreground silhouette, oriented edge fragments and the
// directional distance transform used by oriented chamfer matching (docs/method.md §3).
#pragma once

#include <cmath>
#include <opencv2/core.hpp>
#include <vector>

#include "mocap/types.h"

namespace mocap {

// Robust Geman-McClure penalty rho(d) = d^2 / (d^2 + sigma^2) (paper §4, "robustified").
inline double GemanMcClure(double d, double sigma) {
  const double d2 = d * d;
  return d2 / (d2 + sigma * sigma);
}

// Orientation difference modulo pi, in [0, pi/2].
double OrientationDistance(double theta_a, double theta_b);

// Fragment metric d_P(p, q) = |p_xy - q_xy| + lambda * dtheta (FDCM), px.
inline double FragmentDistance(const Fragment& p, const Fragment& q, double lambda) {
  const double dx = p.x - q.x, dy = p.y - q.y;
  return std::sqrt(dx * dx + dy * dy) + lambda * OrientationDistance(p.theta, q.theta);
}

struct ForegroundOptions {
  double threshold = 30.0;          // colour difference (max over BGR channels, 0..255) that counts
  int open_radius = 1;              // px, morphological opening removes speckle noise
  int close_radius = 3;             // px, closing fills small holes
  double min_area_fraction = 0.05;  // keep components of at least this fraction of the largest
  double blur_sigma = 1.0;          // px, Gaussian blur of both images before differencing
};

// Background subtraction: |image - background| > threshold, then opening, closing and keeping the
// largest connected components. Both inputs are 8-bit BGR of the same size; the result is CV_8U
// with 255 on the foreground.
cv::Mat ExtractForeground(const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                          const ForegroundOptions& options);

struct EdgeOptions {
  bool appearance = true;   // "SA" when true (silhouette + appearance), "S" when false
  double canny_low = 40.0;  // Canny hysteresis thresholds on the gray image
  double canny_high = 100.0;
  int foreground_dilation = 3;        // px: appearance edges must lie in the dilated foreground
  double mask_smoothing_sigma = 1.5;  // px, Gaussian smoothing of the mask for silhouette theta
  int max_fragments = 1000;           // N_obs: deterministic subsampling (even stride) above this
};

// Oriented observation fragments O^c: silhouette boundary pixels (theta from the smoothed mask's
// gradient + pi/2) and, with `appearance`, Canny edges of the gray image inside the dilated
// foreground (theta from the image gradient + pi/2). theta in [0, pi). Deterministic.
std::vector<Fragment> ExtractEdgeFragments(const cv::Mat& image_bgr, const cv::Mat& foreground,
                                           const EdgeOptions& options);

struct DistanceTransformOptions {
  int orientations = 60;     // Q channels, theta_q = (q + 0.5) pi / Q
  double lambda_step = 0.5;  // px of penalty per orientation channel step (orientation relaxation)
  double truncation = 30.0;  // tau, px: distances are clamped here
};

// Directional distance transform (fast directional chamfer matching, Liu et al. CVPR 2010):
//   DT_q(x) = Euclidean distance to the nearest fragment in channel q, truncated at tau;
//   DT3(x, q) = min_q' DT_q'(x) + lambda_step * circdist(q, q'),
// built once per frame and camera so that a model fragment's distance is one lookup.
class DirectionalDistanceTransform {
 public:
  DirectionalDistanceTransform() = default;
  DirectionalDistanceTransform(const std::vector<Fragment>& fragments, int width, int height,
                               const DistanceTransformOptions& options);

  // DT3 at the nearest pixel and orientation channel, px. Outside the image: the truncation tau.
  float Lookup(float x, float y, float theta) const;
  int Channel(float theta) const;
  int width() const { return width_; }
  int height() const { return height_; }
  const DistanceTransformOptions& options() const { return options_; }

 private:
  int width_ = 0, height_ = 0;
  DistanceTransformOptions options_;
  std::vector<cv::Mat> channels_;  // Q images of CV_32F, DT3
};

}  // namespace mocap
