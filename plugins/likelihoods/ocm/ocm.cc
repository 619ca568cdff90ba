// Likelihood plugin "ocm": oriented chamfer matching (paper Eq. 3) and its probabilistic
// decomposition into one conditional cost per link (paper §3.3-3.4, Eqs. 4-10).
//
// Per frame (PrepareFrame): foreground, observation fragments O^c, the directional distance
// transform, and from the prior pose X-bar the edge prior P(l|o,c) (Eq. 9), the fragment weights
// W^c_{l,i} = P(x=o_i|l,c) (Eq. 4) and the camera weights P(c|l) (Eq. 5).
// Per pose (Evaluate): the model fragments Pi^c(X), then
//   d(pi, O^c) = rho(DT3(pi))                     model -> observation, one lookup each
//   d(o, Pi^c(X)) = rho(min_pi d_P(o, pi))       observation -> model, grid search
//   psi^c = mean_o d(o, Pi) + mean_pi d(pi, O)    (Eq. 3), psi = mean over cameras
//   phi_l^c = sum_i W_{l,i} d(o_i, Pi) + mean_{pi in Pi_l} d(pi, O)   (Eq. 6, hard labels Eq. 10)
//   phi_l = sum_c P(c|l) phi_l^c                  (Eq. 7)
// The per-camera scaffolding (parallel preparation, P(c|l), parallel batches, Eqs. 3 and 7) is
// DecomposedLikelihood's; this file holds the features and the per-camera costs.
#include <algorithm>
#include <cmath>
#include <limits>

#include "mocap/chamfer.h"
#include "mocap/decomposed_likelihood.h"
#include "mocap/edge_prior.h"
#include "mocap/observation.h"
#include "mocap/plugin.h"
#include "mocap/profile.h"
#include "mocap/render.h"

namespace mocap {
namespace {

struct OcmOptions {
  ForegroundOptions foreground;
  EdgeOptions edges;
  DistanceTransformOptions dt;
  ContourOptions contour;
  double sigma = 10.0;        // px, Geman-McClure scale (docs/method.md: not in the paper, [I])
  double temperature = 15.0;  // T of the edge prior, Eq. (9) [P]
  bool visibility_weights = true;  // P(c|l) from Eq. (5); false: uniform (the literature's mean)
  bool decompose = true;           // compute the per-link costs phi_l

  // d_P's orientation weight in px/rad, consistent with the DT's lambda_step per channel.
  double Lambda() const { return dt.lambda_step * dt.orientations / M_PI; }
};

OcmOptions ReadOptions(const ConfigNode& node) {
  ConfigReader r(node);
  OcmOptions o;
  o.edges.appearance = r.Choice("edges", "SA", {"S", "SA"}) == "SA";
  ReadForegroundOptions(&r, &o.foreground);
  o.edges.canny_low = r.Double("canny_low", o.edges.canny_low, 1, 1000);
  o.edges.canny_high = r.Double("canny_high", o.edges.canny_high, 1, 1000);
  o.edges.max_fragments = r.Int("max_fragments", o.edges.max_fragments, 10, 100000);
  o.dt.orientations = r.Int("orientations", o.dt.orientations, 1, 180);
  o.dt.lambda_step = r.Double("lambda_step", o.dt.lambda_step, 0, 100);
  o.dt.truncation = r.Double("truncation_px", o.dt.truncation, 1, 500);
  o.contour.spacing_px = r.Double("model_spacing_px", o.contour.spacing_px, 0.25, 50);
  o.contour.occlusion_test = r.Bool("occlusion_test", o.contour.occlusion_test);
  o.sigma = r.Double("sigma_px", o.sigma, 0.1, 1000);
  o.temperature = r.Double("temperature", o.temperature, 1e-6, 1e9);
  o.visibility_weights =
      r.Choice("camera_weights", "visibility", {"visibility", "uniform"}) == "visibility";
  o.decompose = r.Bool("decompose", o.decompose);
  RefuseDecompositionOptionsWhenNotDecomposing(r, o.decompose);
  r.Finish();
  if (o.edges.canny_low > o.edges.canny_high) {
    throw ConfigError(node.ChildPointer("canny_low"), "must be <= canny_high");
  }
  return o;
}

class OcmLikelihood final : public DecomposedLikelihood {
 public:
  explicit OcmLikelihood(const ConfigNode& node) : OcmLikelihood(ReadOptions(node)) {}

 private:
  explicit OcmLikelihood(const OcmOptions& options)
      : DecomposedLikelihood(options.decompose, options.visibility_weights), options_(options) {}

  struct View {
    cv::Mat foreground;
    std::vector<Fragment> fragments;  // O^c
    DirectionalDistanceTransform dt;
  };
  struct OcmScratch : Scratch {
    std::vector<Eigen::Vector3f> face_normals;  // of the posed mesh, shared by its cameras
    ContourScratch contour;
    std::vector<Fragment> pi;  // Pi^c(X) of the pose and camera being evaluated
    ModelFragmentIndex index;
    std::vector<float> d_obs, d_mod;
    // Per-camera accumulators of the decomposition, reused across poses.
    std::vector<double> mod_sum;
    std::vector<int> mod_count;
    std::vector<double> link_sum;  // L: sum_i W_{l,i} d(o_i, Pi)
  };

  std::unique_ptr<Scratch> NewScratch() const override { return std::make_unique<OcmScratch>(); }

  void BeginPose(Scratch* scratch) const override {
    OcmScratch* s = static_cast<OcmScratch*>(scratch);
    ComputeFaceNormals(s->mesh, &s->face_normals);
  }

  void BeginFrame(int num_cameras) override { views_.assign(num_cameras, View{}); }

  void PrepareCamera(int c, const cv::Mat& image, const Mesh* prior_mesh,
                     EdgePrior* prior) override {
    const Camera& camera = cameras()[c];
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
      profile::Scope scope("prepare/distance_transform");
      v.dt = features_.DistanceTransform(c, v.fragments, camera.width, camera.height, options_.dt);
    }
    if (prior_mesh) {
      profile::Scope scope("prepare/edge_prior");
      CameraPrior(c, *prior_mesh, prior);
    }
  }

  // Eq. (9) on Pi^c(X-bar).
  bool CameraPrior(int c, const Mesh& prior_mesh, EdgePrior* prior) override {
    const std::vector<Fragment> pi =
        SynthesizeContourFragments(prior_mesh, cameras()[c], options_.contour);
    *prior = ComputeEdgePrior(views_[c].fragments, pi, num_links(), options_.Lambda(),
                              options_.temperature);
    return true;
  }

  bool provides_distance_transforms() const override { return true; }

  void ObserveCamera(int c, ObservationView* view) const override {
    view->foreground = views_[c].foreground;
    view->fragments = views_[c].fragments;
    view->distance_transform = views_[c].dt;
    const Eigen::MatrixXd& p = edge_prior(c).label_prob;
    for (int i = 0; i < p.rows(); ++i) p.row(i).maxCoeff(&view->fragments[i].link);
  }

  double CameraCost(int c, Scratch* scratch, double* link_cost) const override {
    OcmScratch* s = static_cast<OcmScratch*>(scratch);
    const Camera& camera = cameras()[c];
    const View& v = views_[c];
    const float tau = static_cast<float>(options_.dt.truncation);
    const float lambda = static_cast<float>(options_.Lambda());
    const double sigma = options_.sigma;
    const int L = num_links();
    {
      profile::Scope scope("evaluate/contours");
      SynthesizeContourFragments(s->mesh, camera, options_.contour, &s->contour, &s->pi,
                                 &s->face_normals);
    }
    const std::vector<Fragment>& pi = s->pi;
    const int no = static_cast<int>(v.fragments.size());
    const int nm = static_cast<int>(pi.size());
    if (nm == 0 || no == 0) {  // nothing to match: the worst cost, rho -> 1 on both terms
      if (link_cost) std::fill(link_cost, link_cost + L, 2.0);
      return 2.0;
    }
    {
      profile::Scope scope("evaluate/obs_to_model");
      s->index.Build(pi, tau);
      s->d_obs.resize(no);
      s->d_mod.resize(nm);
      s->index.NearestAll(v.fragments, lambda, s->d_obs.data());
    }
    double sum_obs = 0, sum_mod = 0;
    for (int i = 0; i < no; ++i) {
      s->d_obs[i] = static_cast<float>(GemanMcClure(s->d_obs[i], sigma));
      sum_obs += s->d_obs[i];
    }
    {
      profile::Scope scope("evaluate/model_to_obs");
      for (int k = 0; k < nm; ++k) {
        s->d_mod[k] =
            static_cast<float>(GemanMcClure(v.dt.Lookup(pi[k].x, pi[k].y, pi[k].theta), sigma));
        sum_mod += s->d_mod[k];
      }
    }
    const double mean_mod = sum_mod / nm;
    const double psi = sum_obs / no + mean_mod;  // Eq. (3)
    if (!link_cost) return psi;
    profile::Scope scope("evaluate/decomposition");  // to the end: Eq. (6)
    // Eq. (6) with hard model labels (Eq. 10); a link without fragments gets the camera's mean
    // model->observation distance as a neutral second term.
    s->mod_sum.assign(L, 0.0);
    s->mod_count.assign(L, 0);
    for (int k = 0; k < nm; ++k) {
      s->mod_sum[pi[k].link] += s->d_mod[k];
      ++s->mod_count[pi[k].link];
    }
    // a_l = sum_i W_{l,i} d(o_i, Pi), accumulated over i in order for all links at once: W is
    // L x |O| column-major, so column i is contiguous and the inner loop over the links runs in
    // SIMD lanes. Each a_l sees the same additions in the same order as a sequential dot
    // product (what Eigen does on W's strided rows), so the same bits.
    const EdgePrior& prior = edge_prior(c);
    s->link_sum.assign(L, 0.0);
    double* a = s->link_sum.data();
    const double* w = prior.weights.data();
    for (int i = 0; i < no; ++i) {
      const double d = s->d_obs[i];
      const double* wi = w + static_cast<std::ptrdiff_t>(i) * L;
      for (int l = 0; l < L; ++l) a[l] += wi[l] * d;
    }
    for (int l = 0; l < L; ++l) {
      const double b = s->mod_count[l] > 0 ? s->mod_sum[l] / s->mod_count[l] : mean_mod;
      link_cost[l] = a[l] + b;
    }
    return psi;
  }

  OcmOptions options_;
  // Per camera: the background blurred once instead of every frame, the working memory kept.
  CameraFeatureExtractors features_;
  std::vector<View> views_;
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN("likelihood", Likelihood, mocap::OcmLikelihood, "ocm",
                    "Oriented chamfer matching (Eq. 3) with per-link decomposition (Eqs. 4-10)",
                    "edges (\"SA\"): \"S\" silhouette edges only, \"SA\" silhouette + appearance\n"
                    "sigma_px (10): Geman-McClure scale\n"
                    "temperature (15): T of the edge prior, Eq. (9)\n"
                    "camera_weights (\"visibility\"): P(c|l) by Eq. (5), or \"uniform\"\n"
                    "decompose (true): compute per-link costs phi_l, Eqs. 6-7\n"
                    "orientations (60), lambda_step (0.5), truncation_px (30): directional DT\n"
                    "canny_low (40), canny_high (100), max_fragments (1000)\n"
                    "model_spacing_px (2), occlusion_test (true): model fragment "
                    "synthesis\n" MOCAP_FOREGROUND_OPTIONS_HELP)
