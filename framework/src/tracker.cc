#include "mocap/tracker.h"

#include <stdexcept>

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

Tracker::Tracker(const PluginRegistry& registry, const Json& run, const Json& model_options,
                 std::uint64_t seed) {
  model_ = registry.CreateModel(TypeOf(run, "model"), ConfigNode(model_options, "/model/options"),
                                "/model/type");
  likelihood_ = registry.CreateLikelihood(
      TypeOf(run, "likelihood"), ConfigNode(OptionsOf(run["likelihood"]), "/likelihood/options"),
      "/likelihood/type");
  const LikelihoodCapabilities caps{likelihood_->decomposable(),
                                    static_cast<int>(model_->links().size())};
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
      ConfigNode(run.contains("prediction") ? run["prediction"] : no_prediction, "/prediction"));
  context_ = std::make_unique<SearchContext>(*model_, *likelihood_, seed);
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
  predicted_ = prediction_->Predict(*model_);
  context_->ResetFrameStats();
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
  State x = predicted_;
  for (auto& stage : stages_) x = stage->Run(x, *context_);
  prediction_->Update(x);
  out.estimate = std::move(x);
  out.evaluations = context_->evaluations();
  out.residual_evaluations = context_->residual_evaluations();
  out.layer_costs = context_->layer_costs();
  return out;
}

}  // namespace mocap
