// Likelihood plugin "appearance": each link's colours, learned on the first frame, against the
// image colours under its surface. Edge and silhouette costs say where the body's outlines are,
// not which part is which: a bare forearm laid over the shirt's edges costs as little as the
// forearm where it is (the punches, docs/method.md §3 and §5g). The colours tell them apart.
// Meant as an added term beside the chamfer cost:  "likelihood": {"type": "ocm", "add":
// [{"type": "appearance", "weight": w}]}. It decomposes by construction: every surface point
// belongs to one link, so phi_l is the mean cost of link l's points, with no edge prior (Eq. 9)
// needed.
//
// On the first frame after PrepareSequence, from the prior pose X-bar (the start):
//   the mesh posed at X-bar is sampled every spacing_mm (SampleSurface), each point rigid in its
//   link's frame; in every camera a point that is seen (rendered depth), well inside its own
//   link's region and on the foreground gives its pixel's colour (BGR); each link's colours are
//   clustered into a palette of `colours` (k-means: a striped shirt has two).
// Per pose, per camera: the points are moved with their links and projected; a point counts
// where it faces the camera and is not behind another point (a z-buffer of the points at
// 1 / scale_down resolution, each splatted over 3 x 3 cells, tolerance depth_mm). Its cost is
//     rho = 1                   off the foreground (the model where the observation is not),
//     rho = d^2 / (1 + d^2)     else, d^2 = min over the palette's colours E of
//                               (CD / chroma_sigma)^2 + (log alpha / brightness_sigma)^2,
//   with alpha = I.E / E.E and CD = |I - alpha E| the brightness and chromaticity distortions of
//   the pixel's colour I against E (Horprasert et al., as the foreground's shadow test): the
//   shading of a surface turned from the light changes alpha, not CD, and sensor noise is a
//   number of grey levels whatever the colour, so CD is compared in grey levels,
// phi_l = the mean rho of link l's counted points over all cameras (0.5 when none counts: no
// say), psi = the mean rho of all counted points.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "mocap/decomposed_likelihood.h"
#include "mocap/observation.h"
#include "mocap/plugin.h"
#include "mocap/profile.h"
#include "mocap/render.h"

namespace mocap {
namespace {

struct AppearanceOptions {
  ForegroundOptions foreground;
  double spacing_mm = 40;         // surface points this far apart
  int colours = 4;                // palette size per link
  double chroma_sigma = 15;       // grey levels: the scale of the chromaticity distortion
  double brightness_sigma = 0.7;  // the scale of log alpha (shading changes brightness)
  int scale_down = 4;             // z-buffer resolution divisor
  double depth_mm = 60;           // a point within this of the nearest one in its cell is seen
  int min_samples = 10;           // a link learned from fewer pixels has no palette (no say)
  double facing = 0.3;            // a point counts when its normal's cosine to the view is this
};

AppearanceOptions ReadOptions(const ConfigNode& node) {
  ConfigReader r(node);
  AppearanceOptions o;
  o.spacing_mm = r.Double("spacing_mm", o.spacing_mm, 5, 1000);
  o.colours = r.Int("colours", o.colours, 1, 8);
  o.chroma_sigma = r.Double("chroma_sigma", o.chroma_sigma, 1e-3, 255);
  o.brightness_sigma = r.Double("brightness_sigma", o.brightness_sigma, 1e-3, 100);
  o.scale_down = r.Int("scale_down", o.scale_down, 1, 32);
  o.depth_mm = r.Double("depth_mm", o.depth_mm, 0, 1e4);
  o.min_samples = r.Int("min_samples", o.min_samples, 1, 100000);
  o.facing = r.Double("facing", o.facing, 0, 0.99);
  ReadForegroundOptions(&r, &o.foreground);
  r.Finish();
  return o;
}

class AppearanceLikelihood final : public Likelihood {
 public:
  explicit AppearanceLikelihood(const ConfigNode& node) : o_(ReadOptions(node)) {}

  void PrepareSequence(const SequenceInput& sequence, const BodyModel& model) override {
    sequence_ = sequence;
    model_ = &model;
    points_.clear();
    palette_.assign(model.links().size(), {});
    learned_ = false;
  }

  void PrepareFrame(const FrameInput& frame, const State& prior) override {
    if (!model_) throw std::runtime_error("appearance: PrepareFrame before PrepareSequence");
    const size_t nc = sequence_.cameras.size();
    if (frame.images.size() != nc) {
      throw std::runtime_error("appearance: frame " + std::to_string(frame.frame) + " has " +
                               std::to_string(frame.images.size()) + " images for " +
                               std::to_string(nc) + " cameras");
    }
    foreground_.resize(nc);
    features_img_.resize(nc);
    half_colour_.resize(nc);
    half_foreground_.resize(nc);
    tbb::parallel_for(size_t{0}, nc, [&](size_t c) {
      profile::Scope scope("prepare/appearance");
      const cv::Mat mask = c < sequence_.masks.size() ? sequence_.masks[c] : cv::Mat();
      foreground_[c] = extractors_.Foreground(static_cast<int>(c), frame.images[c],
                                              sequence_.backgrounds[c], o_.foreground, mask);
      features_img_[c] = Features(frame.images[c]);
      cv::resize(features_img_[c], half_colour_[c], cv::Size(), 0.5, 0.5, cv::INTER_AREA);
      cv::resize(foreground_[c], half_foreground_[c], half_colour_[c].size(), 0, 0, cv::INTER_AREA);
    });
    if (!learned_) Learn(prior);
    // Each link's rho at every foreground pixel of a half-resolution image, once per frame, so
    // that a pose costs one lookup per point (the frame's colours do not depend on the pose).
    rho_.assign(nc, std::vector<cv::Mat>(palette_.size()));
    tbb::parallel_for(size_t{0}, nc * palette_.size(), [&](size_t k) {
      profile::Scope scope("prepare/appearance");
      const size_t c = k / palette_.size(), l = k % palette_.size();
      if (!palette_[l].empty()) rho_[c][l] = CostImage(c, palette_[l]);
    });
  }

  void Evaluate(const std::vector<State>& poses, CostBatch* out) const override {
    const int n = static_cast<int>(poses.size());
    const int nl = static_cast<int>(model_->links().size());
    out->total.setZero(n);
    out->link.setZero(n, nl);
    tbb::parallel_for(tbb::blocked_range<int>(0, n), [&](const tbb::blocked_range<int>& range) {
      std::vector<double> sum(nl), count(nl);
      std::vector<float> zbuffer;
      std::vector<Eigen::Vector2d> uv(points_.size());
      std::vector<double> depth(points_.size());
      for (int j = range.begin(); j != range.end(); ++j) {
        std::fill(sum.begin(), sum.end(), 0.0);
        std::fill(count.begin(), count.end(), 0.0);
        const std::vector<Eigen::Isometry3d> frames = model_->ForwardKinematics(poses[j]);
        for (size_t c = 0; c < sequence_.cameras.size(); ++c) {
          CameraCost(c, frames, &uv, &depth, &zbuffer, &sum, &count);
        }
        double all = 0, all_count = 0;
        for (int l = 0; l < nl; ++l) {
          out->link(j, l) = count[l] > 0 ? sum[l] / count[l] : 0.5;
          all += sum[l];
          all_count += count[l];
        }
        out->total[j] = all_count > 0 ? all / all_count : 1.0;
      }
    });
  }

  bool decomposable() const override { return true; }

  ObservationView Observation(int c) const override {
    ObservationView view;
    if (c >= 0 && c < static_cast<int>(foreground_.size())) view.foreground = foreground_[c];
    return view;
  }

 private:
  // The frame as CV_32FC3 BGR, read per point.
  static cv::Mat Features(const cv::Mat& bgr) {
    cv::Mat out;
    bgr.convertTo(out, CV_32FC3);
    return out;
  }

  // The surface points and each link's palette, from the prior pose of the first frame.
  void Learn(const State& prior) {
    Mesh posed = model_->RestMesh();
    model_->PoseMesh(prior, &posed);
    points_ = SampleSurface(posed, o_.spacing_mm, model_->ForwardKinematics(prior));
    std::vector<std::vector<cv::Vec3f>> samples(model_->links().size());
    for (size_t c = 0; c < sequence_.cameras.size(); ++c) {
      const Camera& camera = sequence_.cameras[c];
      const RenderBuffers render = RasterizeMesh(posed, camera, RasterOptions{});
      for (const SurfacePoint& p : points_) {
        Eigen::Vector2d uv;
        if (!camera.Project(p.world, &uv) || !camera.Inside(uv)) continue;
        const int u = static_cast<int>(std::lround(uv.x())),
                  v = static_cast<int>(std::lround(uv.y()));
        // Well inside the link: its colour, not a neighbour's.
        if (!SeenInsideLink(render, camera, p.world, p.link, u, v, 30.0, 3)) continue;
        if (foreground_[c].at<uint8_t>(v, u) == 0) continue;
        samples[p.link].push_back(features_img_[c].at<cv::Vec3f>(v, u));
      }
    }
    for (size_t l = 0; l < samples.size(); ++l) {
      palette_[l].clear();
      if (static_cast<int>(samples[l].size()) < o_.min_samples) continue;
      const int k = std::min<int>(o_.colours, static_cast<int>(samples[l].size()));
      cv::Mat data(static_cast<int>(samples[l].size()), 3, CV_32F, samples[l].data());
      cv::Mat labels, centres;
      cv::setRNGSeed(1);  // deterministic palettes
      cv::kmeans(data, k, labels,
                 cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3), 3,
                 cv::KMEANS_PP_CENTERS, centres);
      for (int i = 0; i < centres.rows; ++i)
        palette_[l].emplace_back(centres.at<float>(i, 0), centres.at<float>(i, 1),
                                 centres.at<float>(i, 2));
    }
    learned_ = true;
  }

  // rho of one palette at every pixel of camera c at half resolution: 1 off the foreground.
  cv::Mat CostImage(size_t c, const std::vector<cv::Vec3f>& palette) const {
    const cv::Mat& colour = half_colour_[c];
    const cv::Mat& fg = half_foreground_[c];
    cv::Mat out(colour.size(), CV_32F, cv::Scalar(1.0f));
    const double ic = 1.0 / (o_.chroma_sigma * o_.chroma_sigma);
    const double ib = 1.0 / (o_.brightness_sigma * o_.brightness_sigma);
    std::vector<double> inverse_norm;
    for (const cv::Vec3f& e : palette)
      inverse_norm.push_back(1.0 / std::max(1.0, static_cast<double>(e.dot(e))));
    for (int y = 0; y < colour.rows; ++y) {
      const cv::Vec3f* in = colour.ptr<cv::Vec3f>(y);
      const uint8_t* f = fg.ptr<uint8_t>(y);
      float* o = out.ptr<float>(y);
      for (int x = 0; x < colour.cols; ++x) {
        if (f[x] < 128) continue;
        const cv::Vec3f& i = in[x];
        const double ii = i.dot(i);
        double d2 = std::numeric_limits<double>::infinity();
        for (size_t k = 0; k < palette.size(); ++k) {
          const double ie = i.dot(palette[k]);
          const double alpha = std::max(1e-3, ie * inverse_norm[k]);
          const double cd2 = std::max(0.0, ii - ie * ie * inverse_norm[k]);  // |I - alpha E|^2
          const double b = std::log(alpha);
          d2 = std::min(d2, cd2 * ic + b * b * ib);
        }
        o[x] = static_cast<float>(d2 / (1 + d2));
      }
    }
    return out;
  }

  // Adds camera c's rho of every counted point to its link's sum and count.
  void CameraCost(size_t c, const std::vector<Eigen::Isometry3d>& frames,
                  std::vector<Eigen::Vector2d>* uv, std::vector<double>* depth,
                  std::vector<float>* zbuffer, std::vector<double>* sum,
                  std::vector<double>* count) const {
    const Camera& camera = sequence_.cameras[c];
    const Eigen::Vector3d centre = -camera.R.transpose() * camera.T;
    const int s = o_.scale_down;
    const int zw = (camera.width + s - 1) / s, zh = (camera.height + s - 1) / s;
    zbuffer->assign(static_cast<size_t>(zw) * zh, std::numeric_limits<float>::infinity());
    constexpr double kHidden = -1;
    for (size_t i = 0; i < points_.size(); ++i) {
      const SurfacePoint& p = points_[i];
      (*depth)[i] = kHidden;
      if (palette_[p.link].empty()) continue;
      const Eigen::Isometry3d& f = frames[p.link];
      const Eigen::Vector3d w = f * p.local;
      // Facing the camera clearly: a point at a grazing angle lies on the outline, where the
      // pixel mixes the link's colour with what is behind it.
      const Eigen::Vector3d ray = (w - centre).normalized();
      if ((f.linear() * p.local_normal).dot(ray) > -o_.facing) continue;
      if (!camera.Project(w, &(*uv)[i]) || !camera.Inside((*uv)[i])) continue;
      const double z = (camera.R * w + camera.T).z();
      (*depth)[i] = z;
      const int cx = static_cast<int>((*uv)[i].x() + 0.5) / s,
                cy = static_cast<int>((*uv)[i].y() + 0.5) / s;
      for (int y = std::max(0, cy - 1); y <= std::min(zh - 1, cy + 1); ++y) {
        for (int x = std::max(0, cx - 1); x <= std::min(zw - 1, cx + 1); ++x) {
          float& cell = (*zbuffer)[static_cast<size_t>(y) * zw + x];
          cell = std::min(cell, static_cast<float>(z));
        }
      }
    }
    for (size_t i = 0; i < points_.size(); ++i) {
      if ((*depth)[i] == kHidden) continue;
      const int u = std::clamp(static_cast<int>(std::lround((*uv)[i].x())), 0, camera.width - 1),
                v = std::clamp(static_cast<int>(std::lround((*uv)[i].y())), 0, camera.height - 1);
      const int cx = std::min(zw - 1, u / s), cy = std::min(zh - 1, v / s);
      if ((*depth)[i] > (*zbuffer)[static_cast<size_t>(cy) * zw + cx] + o_.depth_mm) continue;
      const int link = points_[i].link;
      const cv::Mat& r = rho_[c][link];
      const double rho = r.at<float>(std::min(v / 2, r.rows - 1), std::min(u / 2, r.cols - 1));
      (*sum)[link] += rho;
      (*count)[link] += 1;
    }
  }

  AppearanceOptions o_;
  SequenceInput sequence_;
  const BodyModel* model_ = nullptr;
  CameraFeatureExtractors extractors_;
  std::vector<cv::Mat> foreground_, features_img_;
  std::vector<cv::Mat> half_colour_, half_foreground_;  // 2 x 2 means
  std::vector<std::vector<cv::Mat>> rho_;               // [camera][link], CV_32F, half res
  std::vector<SurfacePoint> points_;
  std::vector<std::vector<cv::Vec3f>> palette_;  // per link
  bool learned_ = false;
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN(
    "likelihood", Likelihood, mocap::AppearanceLikelihood, "appearance",
    "Each link's colours (a palette learned on the first frame) against the image under its "
    "surface points; per-link costs by construction. Meant as an added term (/likelihood/add)",
    "spacing_mm (40): surface points this far apart\n"
    "colours (4): palette size per link, by k-means\n"
    "chroma_sigma (15): grey levels, the scale of the chromaticity distortion; brightness_sigma "
    "(0.7): the scale of the log brightness ratio\n"
    "scale_down (4), depth_mm (60): the points' z-buffer resolution divisor and tolerance\n"
    "min_samples (10): a link learned from fewer pixels has no palette and no say\n"
    "facing (0.3): a point counts when the cosine between its normal and the view is at least "
    "this, away from the outline\n" MOCAP_FOREGROUND_OPTIONS_HELP)
