// The tracker: one way through a sequence, used by `mocap run`, `mocap bench`, `mocap check`
// and the tests.
//
// Built once from a resolved run manifest (docs/architecture.md): the body model, the likelihood,
// the chain of search stages and the prediction. Building it is the validation: every plugin
// parses its own options block, and every search stage is configured with the body model and
// the likelihood's capabilities before anything is asked of it, so that a stage that needs
// per-link costs refuses a likelihood without them here, naming its JSON path.
//
// Per sequence: StartSequence (cameras, backgrounds), Start (the first pose). Per frame:
//   X-bar = prediction; likelihood.PrepareFrame(images, X-bar); x = X-bar;
//   for each stage: x = stage.Run(x); prediction.Update(x).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/config.h"
#include "mocap/likelihood.h"
#include "mocap/prediction.h"
#include "mocap/registry.h"
#include "mocap/search.h"

namespace mocap {

// Recovery (the run manifest's optional /recovery block): when a frame's estimate costs more
// than `cost_ratio` times the median cost of the last `window` frames, the frame is searched
// again from the same prediction with every stage's first-layer spread times `spread`
// (SearchContext::spread_scale), and the cheaper of the two estimates (psi) is kept. At most one
// retry a frame, so a frame costs at most twice its budget (plus two evaluations). Off when the
// block is absent.
struct RecoveryOptions {
  bool enabled = false;
  double cost_ratio = 1.25;
  double spread = 2.0;
  int window = 10;
  // "reference": "recent" (the last `window` frames) or "first" (the first `window` frames of
  // the sequence, kept: a slow drift raises the cost above them, never above the recent ones).
  bool reference_first = false;
  // "per_link": also search again when one link's own cost phi_l (Eq. 7; likelihoods that
  // decompose) exceeds cost_ratio times its median over the reference frames: a lost forearm
  // raises its own cost a lot and psi, the mean over all fragments, a little.
  bool per_link = false;
};
// Reads /recovery; errors name its JSON path.
RecoveryOptions ReadRecoveryOptions(const ConfigNode& block);

// What one Track() call did.
struct FrameEstimate {
  State predicted;               // X-bar
  State estimate;                // the last stage's result
  std::int64_t evaluations = 0;  // poses scored, all stages
  // A refinement's own residual (and Jacobian) evaluations on the image features, all stages.
  std::int64_t residual_evaluations = 0;
  std::vector<double> layer_costs;  // ensemble mean cost per layer, all stages in order
  // Per link, the share of its points the flow stage followed (SearchContext::link_support);
  // empty when no stage measured it.
  std::vector<double> link_support;
  bool recovered = false;  // the recovery searched this frame again (RecoveryOptions)
  double cost = 0;         // psi of the estimate, when the recovery is on (else 0)
};

class Tracker {
 public:
  // `run` is a resolved run manifest (no grid): its /model, /likelihood, /search and
  // /prediction blocks are read. `model_options` replaces /model/options (a sequence may add
  // its subject's dimensions; see dataset.h). Throws ConfigError naming the JSON path.
  Tracker(const PluginRegistry& registry, const Json& run, const Json& model_options,
          std::uint64_t seed);
  ~Tracker();
  Tracker(const Tracker&) = delete;
  Tracker& operator=(const Tracker&) = delete;

  const BodyModel& model() const { return *model_; }
  const Likelihood& likelihood() const { return *likelihood_; }
  const std::vector<std::string>& stage_types() const { return stage_types_; }
  // Evaluations per frame of all stages (known once the stages are configured).
  std::int64_t samples_per_frame() const { return samples_per_frame_; }
  // What the likelihood offers its search stages (given to each stage's Configure).
  LikelihoodCapabilities capabilities() const;

  // What is constant over a sequence. Cameras, backgrounds and masks are copied. `masks`: empty,
  // or one ignore mask per camera (SequenceInput::masks; SequenceReader::Masks).
  void StartSequence(const std::vector<Camera>& cameras, const std::vector<cv::Mat>& backgrounds,
                     const std::vector<cv::Mat>& masks = {});
  // The pose the first frame is predicted from (e.g. the ground truth of the first frame).
  // Throws std::runtime_error when its size is not the model's state size; `what` names it.
  void Start(const State& initial, const std::string& what = "the initial state");
  // Tracks one frame; `images` are 8-bit BGR, one per camera in StartSequence's order.
  // The same as PrepareFrame followed by Search.
  FrameEstimate Track(int frame, const std::vector<cv::Mat>& images);
  // The two halves of Track, for benchmarks and diagnostics: the prediction X-bar and the
  // likelihood's frame preparation (returns X-bar), then the chain of search stages.
  const State& PrepareFrame(int frame, const std::vector<cv::Mat>& images);
  FrameEstimate Search();

 private:
  std::shared_ptr<BodyModel> model_;
  std::shared_ptr<Likelihood> likelihood_;
  std::vector<std::shared_ptr<SearchStage>> stages_;
  std::vector<std::string> stage_types_;
  std::unique_ptr<Prediction> prediction_;
  RecoveryOptions recovery_;
  // psi (and with per_link each phi_l) of the reference frames' estimates (recovery)
  std::vector<Eigen::VectorXd> recent_costs_;
  State last_estimate_;                   // for SearchContext::recent_motion and previous_estimate
  std::vector<cv::Mat> previous_images_;  // the last tracked frame's (SearchContext::images)
  std::unique_ptr<SearchContext> context_;
  std::int64_t samples_per_frame_ = 0;
  int num_cameras_ = -1;
  bool started_ = false;
  bool prepared_ = false;
  State predicted_;
};

// The options block of a manifest block ({} when absent).
const Json& OptionsOf(const Json& block);

}  // namespace mocap
