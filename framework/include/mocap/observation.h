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

// What background subtraction does with cast shadows and highlights.
enum class ShadowHandling {
  kKeep,      // every pixel that passes the difference threshold is foreground (the paper's)
  kSuppress,  // shadows and highlights (below) are background
};

struct ForegroundOptions {
  double threshold = 30.0;          // colour difference (max over BGR channels, 0..255) that counts
  int open_radius = 1;              // px, morphological opening removes speckle noise
  int close_radius = 3;             // px, closing fills small holes
  double min_area_fraction = 0.05;  // keep components of at least this fraction of the largest
  double blur_sigma = 1.0;          // px, Gaussian blur of both images before differencing

  // Shadow and highlight test of Horprasert, Harwood and Davis (1999), on the pixels that pass
  // the threshold. With E the background's colour and I the image's (both blurred, BGR vectors):
  //   brightness distortion     alpha = argmin_a |I - a E|^2 = (I . E) / (E . E)
  //   chromaticity distortion   CD    = |I - alpha E|   (grey levels)
  // a pixel is a shadow when shadow_alpha_low <= alpha < 1 and CD <= chroma_threshold, and a
  // highlight when 1 <= alpha <= highlight_alpha_high and CD <= chroma_threshold: the same
  // colour, only darker or brighter. Anything else that passes the threshold stays foreground.
  // Horprasert et al. normalise each channel by its per-pixel variability over many background
  // frames; a sequence has one background image, so the noise scale is one global number,
  // which chroma_threshold carries (sensor noise is additive, so a fixed number of grey levels
  // fits dark and bright pixels alike). A background pixel darker than 1 grey level in every
  // channel has no chromaticity and is never a shadow.
  ShadowHandling shadows = ShadowHandling::kKeep;
  double shadow_alpha_low = 0.5;      // the darkest shadow, as a fraction of the background
  double highlight_alpha_high = 1.2;  // the brightest highlight, as a multiple of it
  double chroma_threshold = 8.0;      // grey levels: the largest CD of a shadow or highlight
};

// Background subtraction: |image - background| > threshold, without the shadows and highlights
// (ShadowHandling::kSuppress) and the ignored pixels, then opening, closing and keeping the
// largest connected components. Both inputs are 8-bit BGR of the same size; `ignore`, if not
// empty, is CV_8U of that size, nonzero where the result must be 0 (static props, regions that
// are never the person), applied before the morphology and again after the closing. The result
// is CV_8U with 255 on the foreground.
cv::Mat ExtractForeground(const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                          const ForegroundOptions& options, const cv::Mat& ignore = cv::Mat());

// Working images of ExtractForeground and ExtractEdgeFragments. Passed to them and kept, a
// frame reuses the previous one's memory instead of fresh pages (a page fault each, ~4 us on a
// VM, which adds up to more than some of the steps). One per concurrent caller; what it holds
// between calls means nothing.
struct FeatureWorkspace {
  cv::Mat blurred_image, max_diff, mask, labels, stats, centroids;             // foreground
  cv::Mat binary, padded, mask_f, mgx, mgy, on_boundary, gray, edges, region;  // fragments
  std::vector<std::vector<cv::Point>> contours;
};

// ExtractForeground with a memory, for the frames of one camera: the same masks bit for bit,
// without blurring the (unchanging) background again every frame. The blurred background is
// kept and made anew only when a call brings other background pixels (compared in full, so a
// changed background is never missed) or another blur_sigma; a background that is a sub-view
// of a larger image is blurred every call (its blur reads the pixels around it). Calls must not
// overlap.
class ForegroundExtractor {
 public:
  // = ExtractForeground(image_bgr, background_bgr, options, ignore), with the same checks;
  // `work`, if given, holds the working images.
  cv::Mat Extract(const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                  const ForegroundOptions& options, FeatureWorkspace* work = nullptr,
                  const cv::Mat& ignore = cv::Mat());

 private:
  cv::Mat background_;           // a copy of the last background that was blurred
  double background_sigma_ = 0;  // and its blur_sigma
  cv::Mat blurred_background_;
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
// `work`, if given, holds the working images.
std::vector<Fragment> ExtractEdgeFragments(const cv::Mat& image_bgr, const cv::Mat& foreground,
                                           const EdgeOptions& options,
                                           FeatureWorkspace* work = nullptr);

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

// A likelihood's frame features per camera (ExtractForeground, ExtractEdgeFragments and the
// DirectionalDistanceTransform, bit for bit) for its PrepareCamera, which runs concurrently for
// different cameras. What a camera needs from frame to frame is kept per camera (the blurred
// background, the transform's storage); the working images are in workspaces shared by all
// cameras, one per concurrent call, so that there are as many as threads, not as cameras.
// Calls for one camera must not overlap.
class CameraFeatureExtractors {
 public:
  // `ignore`: as ExtractForeground's (empty: none).
  cv::Mat Foreground(int camera, const cv::Mat& image_bgr, const cv::Mat& background_bgr,
                     const ForegroundOptions& options, const cv::Mat& ignore = cv::Mat());
  std::vector<Fragment> EdgeFragments(const cv::Mat& image_bgr, const cv::Mat& foreground,
                                      const EdgeOptions& options);
  DirectionalDistanceTransform DistanceTransform(int camera, const std::vector<Fragment>& fragments,
                                                 int width, int height,
                                                 const DistanceTransformOptions& options);

 private:
  struct Camera {
    ForegroundExtractor foreground;
    DirectionalDistanceTransform::Storage dt;
  };
  class Borrowed;  // a workspace taken from the pool for one call
  Camera& camera(int c);

  std::mutex mutex_;  // guards the two vectors, not their elements
  std::vector<std::unique_ptr<Camera>> cameras_;
  std::vector<std::unique_ptr<FeatureWorkspace>> idle_;  // workspaces not in use
};

}  // namespace mocap
