// The scaffolding every per-camera decomposed likelihood shares (paper §3.3-3.4): the sequence's
// cameras and backgrounds, the per-camera preparation of a frame in parallel, the camera weights
// P(c|l) (Eq. 5), the parallel evaluation of a batch with thread-local scratch, and the
// combination of the per-camera costs into psi (Eq. 3, mean over cameras) and the per-link
// conditional costs phi_l = sum_c P(c|l) phi_l^c (Eq. 7).
//
// A likelihood built on it provides only its features and its per-camera costs:
//   PrepareCamera  camera c's observation features, and with a prior mesh its edge prior
//                  P(l|o,c), W^c (Eqs. 4, 9; see EdgePriorFromDistances)
//   CameraCost     psi^c(X) of one posed mesh, and phi_l^c(X) for every link (Eq. 6)
//   ObserveCamera  camera c's foreground and fragments, for pictures and diagnostics
#pragma once

#include <tbb/enumerable_thread_specific.h>

#include <memory>
#include <vector>

#include "mocap/config.h"
#include "mocap/edge_prior.h"
#include "mocap/likelihood.h"
#include "mocap/types.h"

namespace mocap {

class DecomposedLikelihood : public Likelihood {
 public:
  // `decompose`: compute the per-link costs phi_l. `visibility_weights`: P(c|l) from Eq. (5);
  // false gives the uniform 1/C (the literature's plain mean over cameras).
  DecomposedLikelihood(bool decompose, bool visibility_weights);
  ~DecomposedLikelihood() override;

  void PrepareSequence(const SequenceInput& sequence, const BodyModel& model) final;
  void PrepareFrame(const FrameInput& frame, const State& prior) final;
  // The edge prior and P(c|l) again from a new prior pose, by CameraPrior on every camera;
  // false (nothing changed) when not decomposing or when a camera's CameraPrior cannot.
  bool UpdatePrior(const State& prior) final;
  void Evaluate(const std::vector<State>& poses, CostBatch* out) const final;
  bool decomposable() const final { return decompose_; }
  ObservationView Observation(int c) const final;

  // P(c|l), L x C (Eq. 5); uniform when configured so or when not decomposing.
  const Eigen::MatrixXd& camera_weights() const { return camera_weight_; }

 protected:
  // Per-thread working memory of Evaluate, reused across poses (no allocation per sample). A
  // likelihood that needs more derives from it and returns its type from NewScratch().
  struct Scratch {
    virtual ~Scratch();
    Mesh mesh;                  // the posed mesh of the pose being evaluated
    Eigen::VectorXd link_cost;  // L: phi_l^c of the camera being evaluated
  };
  virtual std::unique_ptr<Scratch> NewScratch() const;

  // Called once per frame before the cameras are prepared: drop the previous frame's features.
  virtual void BeginFrame(int num_cameras) = 0;
  // Camera c's features from its image (called concurrently for different c: write only c's
  // state). `prior_mesh` is the prior pose X-bar's mesh when decomposing, else null; then
  // `prior` is to be filled with camera c's edge prior (Eqs. 4, 5, 9).
  virtual void PrepareCamera(int c, const cv::Mat& image, const Mesh* prior_mesh,
                             EdgePrior* prior) = 0;
  // Camera c's edge prior (Eqs. 4, 9) of the prepared frame's features from another prior mesh
  // (called concurrently for different c), for UpdatePrior. The default returns false: the
  // likelihood cannot relabel its observation within a frame.
  virtual bool CameraPrior(int c, const Mesh& prior_mesh, EdgePrior* prior);
  // Called once per pose, after `scratch->mesh` is posed and before its cameras' CameraCost:
  // for what every camera shares (e.g. face normals). The default does nothing.
  virtual void BeginPose(Scratch* scratch) const;
  // psi^c of `scratch->mesh` in camera c; when `link_cost` is not null also phi_l^c for every
  // link into link_cost[0, L) (Eq. 6). Called concurrently with different scratches.
  virtual double CameraCost(int c, Scratch* scratch, double* link_cost) const = 0;
  // Camera c's foreground and fragments (camera_weights are the base's).
  virtual void ObserveCamera(int c, ObservationView* view) const = 0;

  const BodyModel& model() const { return *model_; }
  const std::vector<Camera>& cameras() const { return cameras_; }
  const cv::Mat& background(int c) const { return backgrounds_[c]; }
  // Camera c's ignore mask (SequenceInput::masks; empty: none), for ExtractForeground.
  const cv::Mat& mask(int c) const { return masks_[c]; }
  int num_links() const { return num_links_; }
  bool decompose() const { return decompose_; }
  // Camera c's edge prior of the prepared frame (empty when not decomposing).
  const EdgePrior& edge_prior(int c) const { return priors_[c]; }

 private:
  void EvaluateOne(const State& x, int j, Scratch* s, CostBatch* out) const;

  const bool decompose_;
  const bool visibility_weights_;
  const BodyModel* model_ = nullptr;
  std::vector<Camera> cameras_;
  std::vector<cv::Mat> backgrounds_;
  std::vector<cv::Mat> masks_;  // one per camera, empty where the sequence has none
  int num_links_ = 0;
  std::vector<EdgePrior> priors_;  // per camera
  Eigen::MatrixXd camera_weight_;  // L x C: P(c|l)
  mutable tbb::enumerable_thread_specific<std::unique_ptr<Scratch>> scratch_;
};

// The options that only the decomposition uses ("temperature" of the edge prior, Eq. 9, and
// "camera_weights", Eq. 5) are errors with decompose: false, not silent no-ops. Call before
// ConfigReader::Finish.
void RefuseDecompositionOptionsWhenNotDecomposing(const ConfigReader& reader, bool decompose);

// The background subtraction keys both likelihood plugins share, into `options` (whose values
// are the defaults):
//   foreground_threshold (30)             ForegroundOptions::threshold, 1..255
//   foreground_shadows ("keep")           "keep" or "suppress" (ForegroundOptions::shadows)
//   foreground_shadow_alpha_low (0.5)     the darkest shadow, (0, 1)
//   foreground_highlight_alpha_high (1.2) the brightest highlight, [1, 10]
//   foreground_chroma_threshold (8)       grey levels, the largest chromaticity distortion
// The last three with "keep" are errors, not silent no-ops.
void ReadForegroundOptions(ConfigReader* reader, ForegroundOptions* options);

// The help lines of these keys, for a plugin's options_help. The thresholds are not written
// "key (default)": the help's pairs are set one at a time (likelihood_conformance_test), and
// they are errors without "suppress".
#define MOCAP_FOREGROUND_OPTIONS_HELP                                                             \
  "foreground_threshold (30): background subtraction, max over B, G, R of |image - background|\n" \
  "foreground_shadows (\"keep\"): \"suppress\" makes shadows and highlights background, by\n"     \
  "  Horprasert et al.'s test, with foreground_shadow_alpha_low = 0.5 and\n"                      \
  "  foreground_highlight_alpha_high = 1.2, the brightness ratio range to the background,\n"      \
  "  and foreground_chroma_threshold = 8 grey levels, the largest colour change"

}  // namespace mocap
