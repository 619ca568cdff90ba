// Per-frame, per-camera image features: foreground silhouette, oriented edge fragments and the
// directional distance transform used by oriented chamfer matching (docs/method.md §3).
#pragma once

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>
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

// ExtractForeground with a memory, for the frames of one camera: the same masks bit for bit,
// without blurring the (unchanging) background again every frame. The blurred background is
// kept and made anew only when a call brings other background pixels (compared in full, so a
// changed background is never missed) or another blur_sigma; the working images are kept
// between calls as well. Calls on one extractor must not overlap.
class ForegroundExtractor {
 public:
  // = ExtractForeground(image_bgr, background_bgr, options), with the same checks.
  cv::Mat Extract(const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                  const ForegroundOptions& options);

 private:
  cv::Mat background_;           // a copy of the last background that was blurred
  double background_sigma_ = 0;  // and its blur_sigma
  cv::Mat blurred_background_;
  cv::Mat blurred_image_, max_diff_, mask_, labels_, stats_, centroids_;
};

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

// ExtractEdgeFragments with its working images kept between calls (one per camera, so that a
// frame reuses the last one's memory instead of fresh pages). Calls must not overlap.
class EdgeExtractor {
 public:
  // = ExtractEdgeFragments(image_bgr, foreground, options), with the same checks.
  std::vector<Fragment> Extract(const cv::Mat& image_bgr, const cv::Mat& foreground,
                                const EdgeOptions& options);

 private:
  cv::Mat binary_, padded_, mask_f_, mgx_, mgy_, on_boundary_, gray_, edges_, region_;
  std::vector<std::vector<cv::Point>> contours_;
};

struct DistanceTransformOptions {
  int orientations = 60;     // Q channels, theta_q = (q + 0.5) pi / Q
  double lambda_step = 0.5;  // px of penalty per orientation channel step (orientation relaxation)
  double truncation = 30.0;  // tau, px: distances are clamped here
};

// Directional distance transform (fast directional chamfer matching, Liu et al. CVPR 2010):
//   DT_q(x) = Euclidean distance to the nearest fragment in channel q, truncated at tau;
//   DT3(x, q) = min_q' DT_q'(x) + lambda_step * circdist(q, q'),
// built once per frame and camera so that a model fragment's distance is one lookup.
//
// Every channel is tau at a pixel with no fragment (of any channel) closer than tau: DT_q is tau
// there, and the relaxation only adds steps. So only the pixels within tau of some fragment are
// stored, as one span [x0, x1) per image row (the row's extent of the fragments' tau-discs), and
// a lookup anywhere else returns tau. A stored row keeps its Q channels side by side, which is
// what the relaxation runs over; a lookup touches one float of it.
class DirectionalDistanceTransform {
 public:
  // Memory for the values (~10 MB for a person in a 656x490 image) that a transform built with
  // it takes over when no transform made from it before still holds it, e.g. once the previous
  // frame's has been dropped: fresh pages cost more than the transform itself.
  class Storage {
   private:
    friend class DirectionalDistanceTransform;
    std::shared_ptr<float[]> buffer_;
    size_t capacity_ = 0;  // floats
  };

  DirectionalDistanceTransform() = default;
  DirectionalDistanceTransform(const std::vector<Fragment>& fragments, int width, int height,
                               const DistanceTransformOptions& options, Storage* storage = nullptr);

  // DT3 at the nearest pixel (round half up) and orientation channel, px. Outside the image (or
  // at a NaN position): the truncation tau.
  float Lookup(float x, float y, float theta) const {
    // The pixel is floor(v + 0.5) in double; for an integer bound a, floor(t) >= a iff t >= a
    // and floor(t) < a iff t < a, so the bounds are checked on t itself. NaN fails both.
    const double ty = static_cast<double>(y) + 0.5;
    if (!(ty >= row0_ && ty < row1_)) return tau_;
    const Span& span = spans_[static_cast<size_t>(static_cast<int>(ty) - row0_)];
    const double tx = static_cast<double>(x) + 0.5;
    if (!(tx >= span.x0 && tx < span.x1)) return tau_;
    const size_t q = static_cast<size_t>(Channel(theta));
    return data_[span.offset + q * static_cast<size_t>(span.x1 - span.x0) +
                 static_cast<size_t>(static_cast<int>(tx) - span.x0)];
  }
  // Orientation channel floor(theta' / pi * Q) of theta' = theta mod pi, clamped to [0, Q).
  int Channel(float theta) const {
    // theta in [0, pi) (model and observed fragments are): the wrap is the identity (fmod of a
    // value in [0, pi) is exact), so the same double expression without it gives the same q.
    if (theta >= 0.f && theta < kPiFloat) {
      return std::min(static_cast<int>(static_cast<double>(theta) / kPi * q_count_), q_count_ - 1);
    }
    return WrappedChannel(theta);
  }
  int width() const { return width_; }
  int height() const { return height_; }
  const DistanceTransformOptions& options() const { return options_; }

 private:
  static constexpr double kPi = 3.14159265358979323846;
  // The smallest float above pi: the floats below it are exactly those below pi.
  static constexpr float kPiFloat = static_cast<float>(kPi);

  // One stored image row: pixels [x0, x1), channel q at data_[offset + q * (x1 - x0)].
  struct Span {
    int x0 = 0, x1 = 0;
    size_t offset = 0;
  };
  int WrappedChannel(float theta) const;

  int width_ = 0, height_ = 0;
  DistanceTransformOptions options_;
  int q_count_ = options_.orientations;
  float tau_ = static_cast<float>(options_.truncation);
  int row0_ = 0, row1_ = 0;  // stored rows [row0_, row1_), spans_[y - row0_]
  std::vector<Span> spans_;
  std::shared_ptr<float[]> data_;  // DT3 of the spans; immutable once built, so copies share it
};

// The per-frame features of one camera (ExtractForeground, ExtractEdgeFragments and the
// DirectionalDistanceTransform, bit for bit) with the camera's working memory kept from frame
// to frame: the blurred background, the working images and the transform's storage. Calls must
// not overlap.
class CameraFeatureExtractor {
 public:
  cv::Mat Foreground(const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                     const ForegroundOptions& options) {
    return foreground_.Extract(image_bgr, background_bgr, options);
  }
  std::vector<Fragment> EdgeFragments(const cv::Mat& image_bgr, const cv::Mat& foreground,
                                      const EdgeOptions& options) {
    return edges_.Extract(image_bgr, foreground, options);
  }
  DirectionalDistanceTransform DistanceTransform(const std::vector<Fragment>& fragments, int width,
                                                 int height,
                                                 const DistanceTransformOptions& options) {
    return DirectionalDistanceTransform(fragments, width, height, options, &dt_storage_);
  }

 private:
  ForegroundExtractor foreground_;
  EdgeExtractor edges_;
  DirectionalDistanceTransform::Storage dt_storage_;
};

// One CameraFeatureExtractor per camera, for a likelihood's PrepareCamera (which runs
// concurrently for different cameras): camera(c) is made on first use and then used by camera
// c's calls only.
class CameraFeatureExtractors {
 public:
  CameraFeatureExtractor& camera(int c);

 private:
  std::mutex mutex_;  // guards the vector, not the extractors
  std::vector<std::unique_ptr<CameraFeatureExtractor>> cameras_;
};

}  // namespace mocap
