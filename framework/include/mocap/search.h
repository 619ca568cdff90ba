// The search-stage interface: one stochastic (or local) optimiser run per frame.
#pragma once

#include <cstdint>
#include <functional>
#include <random>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/likelihood.h"
#include "mocap/profile.h"

namespace mocap {

// What a search stage may use, and where it reports. Not thread-safe; one per run.
class SearchContext {
 public:
  SearchContext(const BodyModel& model, const Likelihood& likelihood, std::uint64_t seed)
      : model_(model), likelihood_(likelihood), rng_(seed) {}

  const BodyModel& model() const { return model_; }
  const Likelihood& likelihood() const { return likelihood_; }
  std::mt19937_64& rng() { return rng_; }
  // The sequence's cameras (Tracker::StartSequence sets them; empty until then), for stages
  // that project the model themselves (a local refinement on image residuals).
  const std::vector<Camera>& cameras() const { return cameras_; }
  void SetCameras(std::vector<Camera> cameras) { cameras_ = std::move(cameras); }

  // Scores a batch and counts the evaluations. Profiled as "search/evaluate" (profile.h): the
  // search's own work is the time of "search" minus this.
  void Evaluate(const std::vector<State>& poses, CostBatch* out) {
    {
      profile::Scope scope("search/evaluate");
      likelihood_.Evaluate(poses, out);
    }
    evaluations_ += static_cast<std::int64_t>(poses.size());
  }
  // Each layer (or iteration) reports the ensemble mean of the overall cost psi (paper Fig. 6a).
  void RecordLayer(double mean_cost) { layer_costs_.push_back(mean_cost); }
  // Recent motion per state coordinate (mm or rad per frame): an exponential average of
  // |x_t - x_(t-1)| over the tracked frames, set by the tracker after every frame (zero until
  // the second). A search may widen its first layer with it on fast motion.
  const Eigen::VectorXd& recent_motion() const { return recent_motion_; }
  void SetRecentMotion(Eigen::VectorXd motion) { recent_motion_ = std::move(motion); }
  // The frame's prediction X-bar (Tracker, before the first stage; empty until then): where
  // every search starts, and what a temporal term of a refinement pulls towards.
  const State& prediction() const { return prediction_; }
  void SetPrediction(const State& x) { prediction_ = x; }
  // Every pose the prediction offers as a start, the prediction first (Prediction::Hypotheses;
  // empty when it offers only the one): a search that starts from the prediction may draw its
  // first layer around each of them in turn.
  const std::vector<State>& hypotheses() const { return hypotheses_; }
  void SetHypotheses(std::vector<State> h) { hypotheses_ = std::move(h); }
  // Poses a stage proposes beside its estimate for a later stage to try, best first (an
  // annealing search's cheapest distinct samples of its last layer); cleared every frame. A
  // local refinement may refine some of them as further starts.
  const std::vector<State>& proposals() const { return proposals_; }
  void SetProposals(std::vector<State> p) { proposals_ = std::move(p); }
  // The frame's images (8-bit BGR, one per camera; Tracker::PrepareFrame) and the previous
  // tracked frame's with its final estimate, for stages that follow the image motion from one
  // frame to the next (optical flow). previous_images() is empty on the first frame after
  // Tracker::Start, and previous_estimate() is then the start state.
  const std::vector<cv::Mat>& images() const { return images_; }
  const std::vector<cv::Mat>& previous_images() const { return previous_images_; }
  const State& previous_estimate() const { return previous_estimate_; }
  void SetImages(std::vector<cv::Mat> images, std::vector<cv::Mat> previous,
                 const State& previous_estimate) {
    images_ = std::move(images);
    previous_images_ = std::move(previous);
    previous_estimate_ = previous_estimate;
  }
  // Per link, the share of its visible surface points whose image motion from the previous frame
  // a stage could follow (the flow stage's forward-backward check), in [0, 1]; -1 where the link
  // showed too few points to tell. Empty when no stage measured it this frame (cleared every
  // frame). A low share says the link moved faster than the flow follows: a later stage may
  // look for it elsewhere (limb_scan's lost_below).
  const std::vector<double>& link_support() const { return link_support_; }
  void SetLinkSupport(std::vector<double> support) { link_support_ = std::move(support); }
  // A factor on a search's first-layer spread: 1, except while the tracker's recovery searches
  // a frame again with a wider spread.
  double spread_scale() const { return spread_scale_; }
  void SetSpreadScale(double scale) { spread_scale_ = scale; }
  // Relabels the prepared frame's observation from the pose `x` (Likelihood::UpdatePrior: the
  // edge prior of Eq. 9 and P(c|l) from x instead of the prediction), for decomposed searches
  // whose own estimate has moved far from the prediction. False when there is no way to (a
  // context without SetPriorUpdate, or a likelihood that cannot). Counted per frame.
  bool UpdatePrior(const State& x) {
    if (!update_prior_ || !update_prior_(x)) return false;
    ++prior_updates_;
    return true;
  }
  void SetPriorUpdate(std::function<bool(const State&)> update) {
    update_prior_ = std::move(update);
  }
  int prior_updates() const { return prior_updates_; }
  // Work a stage does outside Evaluate, e.g. a refinement's own residual and Jacobian
  // evaluations on the image features: reported per frame beside the likelihood evaluations.
  void CountResidualEvaluations(std::int64_t n) { residual_evaluations_ += n; }
  std::int64_t residual_evaluations() const { return residual_evaluations_; }

  std::int64_t evaluations() const { return evaluations_; }
  const std::vector<double>& layer_costs() const { return layer_costs_; }
  void ResetFrameStats() {
    evaluations_ = 0;
    residual_evaluations_ = 0;
    prior_updates_ = 0;
    layer_costs_.clear();
    proposals_.clear();
    link_support_.clear();
  }

 private:
  const BodyModel& model_;
  const Likelihood& likelihood_;
  std::mt19937_64 rng_;
  std::int64_t evaluations_ = 0;
  std::int64_t residual_evaluations_ = 0;
  std::vector<double> layer_costs_;
  std::vector<Camera> cameras_;
  Eigen::VectorXd recent_motion_;
  State prediction_;
  std::vector<State> hypotheses_;
  std::vector<State> proposals_;
  std::vector<double> link_support_;
  std::vector<cv::Mat> images_, previous_images_;
  State previous_estimate_;
  double spread_scale_ = 1.0;
  std::function<bool(const State&)> update_prior_;
  int prior_updates_ = 0;
};

// What a search stage may rely on, given to it before it is asked anything.
struct LikelihoodCapabilities {
  bool per_link_costs = false;  // CostBatch::link is filled (Likelihood::decomposable())
  int links = 0;                // its columns: the body model's links
  // ObservationView::distance_transform is filled (Likelihood::provides_distance_transforms())
  bool distance_transforms = false;
};

class SearchStage {
 public:
  SearchStage() = default;
  SearchStage(const SearchStage&) = delete;
  SearchStage& operator=(const SearchStage&) = delete;
  virtual ~SearchStage();

  // Called once, before SamplesPerFrame and Run, with the body model the stage will search and
  // what the likelihood offers. Throws (std::runtime_error, a one-line reason) when the stage
  // cannot work with them, e.g. a decomposed search with a likelihood without per-link costs;
  // `mocap check` reports it at the stage's JSON path. The default accepts everything.
  virtual void Configure(const BodyModel& model, const LikelihoodCapabilities& capabilities);
  // Refines `start` (the prediction, or the previous stage's estimate) and returns the estimate.
  virtual State Run(const State& start, SearchContext& context) = 0;
  // Evaluations one Run makes, independent of the data (after Configure): exactly, for the
  // sampling searches; an upper bound for a local refinement whose line search may stop early.
  virtual std::int64_t SamplesPerFrame() const = 0;
};

}  // namespace mocap
