// Likelihood plugin "silhouette": the silhouette-overlap baseline (Deutscher & Reid; the
// HumanEva baseline tracker) with the same probabilistic decomposition into one conditional cost
// per link that the paper builds on edge fragments (paper §3.3-3.4, Eqs. 4-9), here built on
// foreground pixels instead.
//
// Everything is computed on a grid reduced by s = scale_down: the observed foreground F^c is
// box-averaged over s x s blocks and thresholded at one half, the model mask M^c(X) is the
// rasterized label image at the same resolution (RasterizeMesh's low-res pixel centres are the
// block centres), so one pose costs one low-res rasterization and one pass over the low-res
// image per camera.
//
// Per frame (PrepareFrame), the edge-prior analogue from the prior pose X-bar:
//   D_l(p) = Euclidean distance (full-resolution px) from the centre of foreground pixel p to
//            the region of link l in the full-resolution label image M^c(X-bar), 0 inside it;
//            for a link not rendered in camera c (occluded or outside the view), the mean
//            distance between the two pixel sets,
//            D_occ^c = (1 / (|F^c| |M^c(X-bar)|)) sum_{p in F^c, q in M^c(X-bar)} |p - q|,
//            the analogue of Eq. (9)'s mean distance between O^c and Pi^c(X-bar) (each set
//            thinned to 2048 points by an even stride). It is of the order of the person's
//            size in the image, large against the in-region distances, so a hidden part keeps
//            a small non-zero probability (and a small P(c|l)) that scales with the view
//            rather than being a constant (the paper's argument). Not the mean over p of
//            min_l D_l(p): that is ~0 (F lies mostly inside M(X-bar)) and would give a hidden
//            part as much mass as a visible one. A prior that renders nothing in camera c makes
//            every D_l equal, i.e. uniform labels.
//   P(l|p,c) ∝ exp(-D_l(p) / T)                                        (Eq. 9)
//   W^c_{l,p} = P(l|p,c) / sum_p' P(l|p',c)                             (Eq. 4)
//   P(c|l) = sum_p P(l|p,c) / sum_c' sum_p P(l|p,c')                    (Eq. 5)
// Per pose (Evaluate):
//   psi^c = 0.5 (|F \ M| / |F| + |M \ F| / |M|)     observation not explained by the model and
//                                                   model not supported by the observation;
//                                                   |M| = 0 gives 1 for the second term,
//                                                   |F| = 0 gives 0 for the first
//   psi = mean over cameras
//   phi_l^c = sum_p W^c_{l,p} [p in F \ M] + |M_l \ F| / |M_l|          (Eq. 6: soft labels for
//             the observation, hard rendered labels for the model, Eq. 10); an empty M_l
//             takes the camera's |M \ F| / |M| as a neutral second term
//   phi_l = sum_c P(c|l) phi_l^c                                        (Eq. 7)
// The per-camera scaffolding (parallel preparation, P(c|l), parallel batches, Eqs. 3 and 7) is
// DecomposedLikelihood's; this file holds the features and the per-camera costs.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>

#include "mocap/decomposed_likelihood.h"
#include "mocap/edge_prior.h"
#include "mocap/observation.h"
#include "mocap/plugin.h"
#include "mocap/profile.h"
#include "mocap/render.h"

namespace mocap {
namespace {

// At most this many points of each set enter the all-pairs mean D_occ (deterministic even
// stride), so that scale_down = 1 does not make PrepareFrame quadratic in the image area.
constexpr int kMaxOccPoints = 2048;

struct SilhouetteOptions {
  ForegroundOptions foreground;
  EdgeOptions edges;   // only for the boundary fragments of Observation(): appearance = false
  int scale_down = 4;  // resolution divisor of F and M
  // T of Eq. (9) in full-resolution px. Smaller than the paper's 15 (chosen for edge
  // fragments): here most foreground pixels lie inside some link's prior region (D = 0 there),
  // so T only has to arbitrate between adjacent links, whose regions are a limb width (~10 px)
  // or less apart; at T = 15 a forearm hanging beside the torso shares most of its label mass
  // with the torso and the thigh (on the synthetic walk a 0.5 rad elbow bend changed phi_lla
  // 3x less than at T = 8, for the same leakage into the legs). 8 px is about one frame of limb
  // motion under the constant-position prediction (~50 mm at 60 Hz, ~7 px at 4.5 m and
  // f = 620 px): a pixel a limb has just moved into keeps ~e^-1 of the weight.
  double temperature = 8.0;
  bool visibility_weights = true;  // P(c|l) from Eq. (5); false: uniform (the literature's mean)
  bool decompose = true;           // compute the per-link costs phi_l
};

SilhouetteOptions ReadOptions(const ConfigNode& node) {
  ConfigReader r(node);
  SilhouetteOptions o;
  o.edges.appearance = false;
  o.scale_down = r.Int("scale_down", o.scale_down, 1, 32);
  ReadForegroundOptions(&r, &o.foreground);
  o.temperature = r.Double("temperature", o.temperature, 1e-6, 1e9);
  o.visibility_weights =
      r.Choice("camera_weights", "visibility", {"visibility", "uniform"}) == "visibility";
  o.decompose = r.Bool("decompose", o.decompose);
  RefuseDecompositionOptionsWhenNotDecomposing(r, o.decompose);
  r.Finish();
  return o;
}

// Bilinear sample of a CV_32F image at (x, y), clamped to the image.
float Bilinear(const cv::Mat& img, double x, double y) {
  x = std::clamp(x, 0.0, img.cols - 1.0);
  y = std::clamp(y, 0.0, img.rows - 1.0);
  const int x0 = std::min(static_cast<int>(x), img.cols - 1);
  const int y0 = std::min(static_cast<int>(y), img.rows - 1);
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const double fx = x - x0, fy = y - y0;
  const float* r0 = img.ptr<float>(y0);
  const float* r1 = img.ptr<float>(y1);
  return static_cast<float>((1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x1]) +
                            fy * ((1 - fx) * r1[x0] + fx * r1[x1]));
}

// Mean Euclidean distance over all pairs of `a` x `b`, each thinned to kMaxOccPoints by an even
// stride. 0 when either set is empty.
double MeanAllPairsDistance(const std::vector<cv::Point2f>& a, const std::vector<cv::Point2f>& b) {
  if (a.empty() || b.empty()) return 0.0;
  const size_t sa = (a.size() + kMaxOccPoints - 1) / kMaxOccPoints;
  const size_t sb = (b.size() + kMaxOccPoints - 1) / kMaxOccPoints;
  double sum = 0;
  size_t count = 0;
  for (size_t i = 0; i < a.size(); i += sa) {
    double row = 0;
    for (size_t k = 0; k < b.size(); k += sb) {
      const float dx = a[i].x - b[k].x, dy = a[i].y - b[k].y;
      row += std::sqrt(dx * dx + dy * dy);
      ++count;
    }
    sum += row;
  }
  return sum / static_cast<double>(count);
}

class SilhouetteLikelihood final : public DecomposedLikelihood {
 public:
  explicit SilhouetteLikelihood(const ConfigNode& node) : SilhouetteLikelihood(ReadOptions(node)) {}

 private:
  explicit SilhouetteLikelihood(const SilhouetteOptions& options)
      : DecomposedLikelihood(options.decompose, options.visibility_weights), options_(options) {}

  struct View {
    cv::Mat foreground;                // full resolution, CV_8U 0/255
    std::vector<Fragment> fragments;   // silhouette boundary, link = argmax P(l|o,c)
    cv::Mat low;                       // F at low resolution, CV_8U 0/1
    cv::Mat fg_index;                  // CV_32S: index of the low-res foreground pixel, else -1
    std::vector<cv::Point> fg_pixels;  // low-res foreground pixels, in fg_index order
    int fg_count = 0;                  // |F|
  };
  struct SilhouetteScratch : Scratch {
    std::vector<int> model_count, model_miss;  // |M_l|, |M_l \ F|
    Eigen::VectorXd uncovered;                 // sum_p W_{l,p} [p in F \ M]
  };

  std::unique_ptr<Scratch> NewScratch() const override {
    return std::make_unique<SilhouetteScratch>();
  }

  void BeginFrame(int num_cameras) override { views_.assign(num_cameras, View{}); }

  void PrepareCamera(int c, const cv::Mat& image, const Mesh* prior_mesh,
                     EdgePrior* prior) override {
    View& v = views_[c];
    {
      profile::Scope scope("prepare/foreground");
      v.foreground = features_.Foreground(c, image, background(c), options_.foreground, mask(c));
    }
    {
      profile::Scope scope("prepare/edges");
      v.fragments = features_.EdgeFragments(image, v.foreground, options_.edges);
    }
    {
      profile::Scope scope("prepare/downsample");
      Downsample(v.foreground, cameras()[c], &v);
    }
    profile::Scope scope("prepare/edge_prior");  // to the end
    if (prior_mesh) *prior = LabelPrior(*prior_mesh, cameras()[c], &v);
  }

  bool CameraPrior(int c, const Mesh& prior_mesh, EdgePrior* prior) override {
    *prior = LabelPrior(prior_mesh, cameras()[c], &views_[c]);
    return true;
  }

  void ObserveCamera(int c, ObservationView* view) const override {
    view->foreground = views_[c].foreground;
    view->fragments = views_[c].fragments;
  }

  // F at the render grid: block (x, y) covers full-resolution pixels [xs, xs + s) x [ys, ys + s),
  // whose centre is where RasterizeMesh samples low-res pixel (x, y). Foreground iff at least
  // half of the block is (area interpolation, threshold 0.5), counted exactly in integers.
  void Downsample(const cv::Mat& fg, const Camera& camera, View* v) const {
    const int s = options_.scale_down;
    const int rows = camera.height / s, cols = camera.width / s;
    v->low = cv::Mat::zeros(rows, cols, CV_8U);
    v->fg_index = cv::Mat(rows, cols, CV_32S, cv::Scalar(-1));
    v->fg_pixels.clear();
    std::vector<int> block(cols);
    for (int y = 0; y < rows; ++y) {
      std::fill(block.begin(), block.end(), 0);
      for (int dy = 0; dy < s; ++dy) {
        const uint8_t* f = fg.ptr<uint8_t>(y * s + dy);
        for (int x = 0; x < cols; ++x) {
          for (int dx = 0; dx < s; ++dx) block[x] += f[x * s + dx] != 0;
        }
      }
      uint8_t* low = v->low.ptr<uint8_t>(y);
      int* index = v->fg_index.ptr<int>(y);
      for (int x = 0; x < cols; ++x) {
        if (2 * block[x] < s * s) continue;
        low[x] = 1;
        index[x] = static_cast<int>(v->fg_pixels.size());
        v->fg_pixels.emplace_back(x, y);
      }
    }
    v->fg_count = static_cast<int>(v->fg_pixels.size());
  }

  // The edge-prior analogue (Eqs. 4, 5, 9) for one camera from the prior mesh; also labels the
  // boundary fragments with their most probable link.
  EdgePrior LabelPrior(const Mesh& prior_mesh, const Camera& camera, View* v) const {
    const int L = num_links();
    const int s = options_.scale_down;
    const cv::Mat labels = RasterizeMesh(prior_mesh, camera, RasterOptions{}).labels;
    // Distances are only needed near F and M(X-bar): the distance transforms run on the bounding
    // box of both (grown by s so that every low-res foreground block is inside). This is exact:
    // the nearest pixel of a link's region lies in the region, hence in the box.
    std::vector<bool> visible(L, false);
    std::vector<cv::Point2f> model_points;
    cv::Mat any = v->foreground.clone();
    for (int y = 0; y < labels.rows; ++y) {
      const int* l = labels.ptr<int>(y);
      uint8_t* a = any.ptr<uint8_t>(y);
      for (int x = 0; x < labels.cols; ++x) {
        if (l[x] < 0 || l[x] >= L) continue;
        visible[l[x]] = true;
        a[x] = 255;
        model_points.emplace_back(static_cast<float>(x), static_cast<float>(y));
      }
    }
    cv::Rect box = cv::boundingRect(any);
    box.x -= s;
    box.y -= s;
    box.width += 2 * s;
    box.height += 2 * s;
    box &= cv::Rect(0, 0, labels.cols, labels.rows);

    // Low-res foreground pixel centres in full-resolution coordinates: u = (x + 0.5) s - 0.5.
    const int nf = v->fg_count;
    std::vector<cv::Point2f> fg_points(nf);
    for (int i = 0; i < nf; ++i) {
      fg_points[i] = cv::Point2f(static_cast<float>((v->fg_pixels[i].x + 0.5) * s - 0.5),
                                 static_cast<float>((v->fg_pixels[i].y + 0.5) * s - 0.5));
    }
    const double d_occ = MeanAllPairsDistance(fg_points, model_points);

    // D (|F| x L) and the same for the boundary fragments, one distance transform per visible
    // link (distance to the nearest zero pixel, so the link's region is the zero set).
    Eigen::MatrixXd d = Eigen::MatrixXd::Constant(nf, L, d_occ);
    const int nfrag = static_cast<int>(v->fragments.size());
    Eigen::MatrixXd d_frag = Eigen::MatrixXd::Constant(nfrag, L, d_occ);
    if (!box.empty()) {
      const cv::Mat crop = labels(box);
      cv::Mat outside(crop.size(), CV_8U), dist;
      for (int l = 0; l < L; ++l) {
        if (!visible[l]) continue;
        for (int y = 0; y < crop.rows; ++y) {
          const int* lab = crop.ptr<int>(y);
          uint8_t* o = outside.ptr<uint8_t>(y);
          for (int x = 0; x < crop.cols; ++x) o[x] = lab[x] == l ? 0 : 255;
        }
        cv::distanceTransform(outside, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
        for (int i = 0; i < nf; ++i) {
          d(i, l) = Bilinear(dist, fg_points[i].x - box.x, fg_points[i].y - box.y);
        }
        for (int k = 0; k < nfrag; ++k) {
          d_frag(k, l) = Bilinear(dist, v->fragments[k].x - box.x, v->fragments[k].y - box.y);
        }
      }
    }
    for (int k = 0; k < nfrag; ++k) d_frag.row(k).minCoeff(&v->fragments[k].link);

    // Eqs. (9), (4), (5).
    return EdgePriorFromDistances(d, options_.temperature);
  }

  double CameraCost(int c, Scratch* scratch, double* link_cost) const override {
    SilhouetteScratch* s = static_cast<SilhouetteScratch*>(scratch);
    const int L = num_links();
    const bool decompose = link_cost != nullptr;
    RasterOptions raster;
    raster.scale_down = options_.scale_down;
    const View& v = views_[c];
    cv::Mat labels;
    {
      profile::Scope scope("evaluate/raster");
      labels = RasterizeMesh(s->mesh, cameras()[c], raster).labels;
    }
    profile::Scope scope("evaluate/overlap");  // to the end: one pass, Eq. (6) included
    s->model_count.assign(L, 0);
    s->model_miss.assign(L, 0);
    s->uncovered.setZero(L);
    int model_total = 0, model_miss = 0, fg_miss = 0;
    const double* w = decompose ? edge_prior(c).weights.data() : nullptr;
    // One pass over the low-res image: M \ F per rendered link, and F \ M with its weights.
    for (int y = 0; y < labels.rows; ++y) {
      const int* lab = labels.ptr<int>(y);
      const uint8_t* f = v.low.ptr<uint8_t>(y);
      const int* index = v.fg_index.ptr<int>(y);
      for (int px = 0; px < labels.cols; ++px) {
        const int l = lab[px];
        if (l >= 0) {
          ++model_total;
          const int miss = f[px] == 0;
          model_miss += miss;
          if (decompose) {
            ++s->model_count[l];
            s->model_miss[l] += miss;
          }
        } else if (f[px]) {
          ++fg_miss;
          if (decompose) {
            s->uncovered += Eigen::Map<const Eigen::VectorXd>(w + std::ptrdiff_t{index[px]} * L, L);
          }
        }
      }
    }
    const double obs_term = v.fg_count > 0 ? static_cast<double>(fg_miss) / v.fg_count : 0.0;
    const double model_term = model_total > 0 ? static_cast<double>(model_miss) / model_total : 1.0;
    if (decompose) {
      for (int l = 0; l < L; ++l) {
        const double b = s->model_count[l] > 0
                             ? static_cast<double>(s->model_miss[l]) / s->model_count[l]
                             : model_term;
        link_cost[l] = s->uncovered[l] + b;  // Eq. (6)
      }
    }
    return 0.5 * (obs_term + model_term);
  }

  SilhouetteOptions options_;
  // Per camera: the background blurred once instead of every frame, the working memory kept.
  CameraFeatureExtractors features_;
  std::vector<View> views_;
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN(
    "likelihood", Likelihood, mocap::SilhouetteLikelihood, "silhouette",
    "Silhouette overlap (Deutscher & Reid / HumanEva baseline) with per-link "
    "decomposition (Eqs. 4-9 on foreground pixels)",
    "scale_down (4): resolution divisor of the foreground and the rendered mask\n"
    "temperature (8): T of the label prior, Eq. (9), full-resolution px\n"
    "camera_weights (\"visibility\"): P(c|l) by Eq. (5), or \"uniform\"\n"
    "decompose (true): compute per-link costs phi_l, Eqs. 6-7\n" MOCAP_FOREGROUND_OPTIONS_HELP)
