#include "mocap/tracker.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "mocap/likelihood_sum.h"
#include "mocap/profile.h"

namespace mocap {

const Json& OptionsOf(const Json& block) {
  static const Json* empty = new Json(Json::object());
  auto it = block.find("options");
  return it == block.end() ? *empty : *it;
}

namespace {

const std::string& TypeOf(const Json& run, const std::string& block) {
  const auto& b = run.at(block);
  if (!b.contains("type") || !b["type"].is_string()) {
    throw ConfigError("/" + block + "/type", "must be a string naming a plugin");
  }
  return b["type"].get_ref<const std::string&>();
}

}  // namespace

LikelihoodCapabilities Tracker::capabilities() const {
  return {likelihood_->decomposable(), static_cast<int>(model_->links().size()),
          likelihood_->provides_distance_transforms()};
}

Tracker::Tracker(const PluginRegistry& registry, const Json& run, const Json& model_options,
                 std::uint64_t seed) {
  model_ = registry.CreateModel(TypeOf(run, "model"), ConfigNode(model_options, "/model/options"),
                                "/model/type");
  likelihood_ = registry.CreateLikelihood(
      TypeOf(run, "likelihood"), ConfigNode(OptionsOf(run["likelihood"]), "/likelihood/options"),
      "/likelihood/type");
  if (run["likelihood"].contains("add")) {
    // Further terms added to the primary likelihood's costs (likelihood_sum.h).
    std::vector<SumLikelihood::Term> terms;
    for (const LikelihoodTermSpec& t :
         ReadLikelihoodTerms(ConfigNode(run["likelihood"]["add"], "/likelihood/add"))) {
      terms.emplace_back(t.weight, registry.CreateLikelihood(t.type, t.options, t.type_pointer));
    }
    likelihood_ = std::make_shared<SumLikelihood>(std::move(likelihood_), std::move(terms));
  }
  const LikelihoodCapabilities caps = capabilities();
  const Json& search = run.at("search");
  if (!search.is_array() || search.empty()) {
    throw ConfigError("/search", "must be a non-empty array of search stages");
  }
  for (size_t i = 0; i < search.size(); ++i) {
    const std::string p = "/search/" + std::to_string(i);
    if (!search[i].contains("type") || !search[i]["type"].is_string()) {
      throw ConfigError(p + "/type", "must be a string naming a search plugin");
    }
    stage_types_.push_back(search[i]["type"].get<std::string>());
    auto stage = registry.CreateSearch(
        stage_types_.back(), ConfigNode(OptionsOf(search[i]), p + "/options"), p + "/type");
    // A stage learns the model and what the likelihood offers before it is asked anything.
    try {
      stage->Configure(*model_, caps);
    } catch (const ConfigError&) {
      throw;
    } catch (const std::exception& e) {
      throw ConfigError(p + "/type", stage_types_.back() + " with likelihood \"" +
                                         TypeOf(run, "likelihood") + "\": " + e.what());
    }
    samples_per_frame_ += stage->SamplesPerFrame();
    stages_.push_back(std::move(stage));
  }
  const Json no_prediction = Json::object();
  prediction_ = CreatePrediction(
      ConfigNode(run.contains("prediction") ? run["prediction"] : no_prediction, "/prediction"),
      model_.get());
  context_ = std::make_unique<SearchContext>(*model_, *likelihood_, seed);
  context_->SetPriorUpdate([l = likelihood_.get()](const State& x) { return l->UpdatePrior(x); });
  const Json absent;  // null: no recovery
  recovery_ = ReadRecoveryOptions(
      ConfigNode(run.contains("recovery") ? run["recovery"] : absent, "/recovery"));
}

RecoveryOptions ReadRecoveryOptions(const ConfigNode& block) {
  RecoveryOptions o;
  if (block.json().is_null()) return o;  // absent: off
  ConfigReader r(block);
  o.enabled = true;
  o.cost_ratio = r.Double("cost_ratio", o.cost_ratio, 1.0, 100);
  o.spread = r.Double("spread", o.spread, 1.0, 100);
  o.window = r.Int("window", o.window, 1, 1000);
  o.reference_first = r.Choice("reference", "recent", {"recent", "first"}) == "first";
  o.per_link = r.Bool("per_link", o.per_link);
  r.Finish();
  return o;
}

Tracker::~Tracker() = default;

void Tracker::StartSequence(const std::vector<Camera>& cameras,
                            const std::vector<cv::Mat>& backgrounds,
                            const std::vector<cv::Mat>& masks) {
  if (cameras.empty() || cameras.size() != backgrounds.size()) {
    throw std::runtime_error("a sequence needs at least one camera and one background per camera");
  }
  SequenceInput input;
  input.cameras = cameras;
  input.backgrounds = backgrounds;
  input.masks = masks;
  likelihood_->PrepareSequence(input, *model_);
  context_->SetCameras(cameras);
  num_cameras_ = static_cast<int>(cameras.size());
  started_ = false;
}

void Tracker::Start(const State& initial, const std::string& what) {
  if (initial.size() != model_->StateSize()) {
    throw std::runtime_error(what + ": state size " + std::to_string(initial.size()) +
                             " does not match the model's " + std::to_string(model_->StateSize()));
  }
  prediction_->Reset(initial);
  recent_costs_.clear();
  last_estimate_ = initial;
  previous_images_.clear();
  context_->SetRecentMotion(Eigen::VectorXd::Zero(initial.size()));
  started_ = true;
}

FrameEstimate Tracker::Track(int frame, const std::vector<cv::Mat>& images) {
  PrepareFrame(frame, images);
  return Search();
}

const State& Tracker::PrepareFrame(int frame, const std::vector<cv::Mat>& images) {
  if (num_cameras_ < 0 || !started_) {
    throw std::logic_error("Tracker: StartSequence and Start come before the first frame");
  }
  if (static_cast<int>(images.size()) != num_cameras_) {
    throw std::runtime_error("frame " + std::to_string(frame) + ": " +
                             std::to_string(images.size()) + " images for " +
                             std::to_string(num_cameras_) + " cameras");
  }
  // One call: the first hypothesis is the prediction (Prediction::Hypotheses).
  std::vector<State> hypotheses = prediction_->Hypotheses(*model_);
  predicted_ = hypotheses.front();
  if (hypotheses.size() < 2) hypotheses.clear();
  context_->ResetFrameStats();
  context_->SetPrediction(predicted_);
  context_->SetHypotheses(std::move(hypotheses));
  context_->SetImages(images, previous_images_, last_estimate_);
  FrameInput input;
  input.frame = frame;
  input.images = images;
  likelihood_->PrepareFrame(input, predicted_);
  prepared_ = true;
  return predicted_;
}

FrameEstimate Tracker::Search() {
  if (!prepared_) throw std::logic_error("Tracker::Search before PrepareFrame");
  prepared_ = false;
  profile::Scope scope("search");  // the stages' work and their likelihood evaluations
  FrameEstimate out;
  out.predicted = predicted_;
  auto run_stages = [&] {
    State x = predicted_;
    for (auto& stage : stages_) x = stage->Run(x, *context_);
    return x;
  };
  State x = run_stages();
  if (recovery_.enabled) {
    CostBatch c;
    context_->Evaluate({x}, &c);
    out.cost = c.total[0];
    // The figures compared: psi, and with per_link every link's own cost phi_l (Eq. 7).
    Eigen::VectorXd costs(1 + (recovery_.per_link ? c.link.cols() : 0));
    costs[0] = out.cost;
    for (int l = 1; l < costs.size(); ++l) costs[l] = c.link(0, l - 1);
    if (static_cast<int>(recent_costs_.size()) >= std::min(3, recovery_.window)) {
      bool jumped = false;
      for (int k = 0; k < costs.size() && !jumped; ++k) {
        std::vector<double> sorted;
        for (const Eigen::VectorXd& r : recent_costs_) {
          if (k < r.size()) sorted.push_back(r[k]);
        }
        if (sorted.empty()) continue;
        std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
        jumped = costs[k] > recovery_.cost_ratio * sorted[sorted.size() / 2];
      }
      if (jumped) {
        // The retry starts as the first search did, from the prediction's edge prior.
        if (context_->prior_updates() > 0) context_->UpdatePrior(predicted_);
        context_->SetSpreadScale(recovery_.spread);
        State retry = run_stages();
        context_->SetSpreadScale(1.0);
        context_->Evaluate({retry}, &c);
        out.recovered = true;
        if (c.total[0] < out.cost) {
          x = std::move(retry);
          out.cost = c.total[0];
          costs[0] = out.cost;
          for (int l = 1; l < costs.size(); ++l) costs[l] = c.link(0, l - 1);
        }
      }
    }
    // "first" keeps the costs of the first `window` frames as the reference: a track that
    // drifts away costs a little more every frame, which a sliding median follows and never
    // flags.
    if (!recovery_.reference_first || static_cast<int>(recent_costs_.size()) < recovery_.window) {
      recent_costs_.push_back(costs);
    }
    if (static_cast<int>(recent_costs_.size()) > recovery_.window) {
      recent_costs_.erase(recent_costs_.begin());
    }
  }
  // Recent motion, for searches that widen their first layer on fast motion: an exponential
  // average (half-life one frame) of the per-coordinate displacement, rotations wrapped.
  {
    Eigen::VectorXd motion = context_->recent_motion();
    if (motion.size() != x.size()) motion = Eigen::VectorXd::Zero(x.size());
    for (int d = 0; d < x.size(); ++d) {
      motion[d] = 0.5 * motion[d] + 0.5 * std::fabs(model_->Difference(d, x[d], last_estimate_[d]));
    }
    context_->SetRecentMotion(std::move(motion));
    last_estimate_ = x;
  }
  // The next frame's previous images: copies, since a caller may reuse its image buffers.
  previous_images_.clear();
  for (const cv::Mat& image : context_->images()) previous_images_.push_back(image.clone());
  prediction_->Update(x);
  out.estimate = std::move(x);
  out.evaluations = context_->evaluations();
  out.residual_evaluations = context_->residual_evaluations();
  out.layer_costs = context_->layer_costs();
  out.link_support = context_->link_support();
  return out;
}

}  // namespace mocap
