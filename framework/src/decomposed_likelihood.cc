#include "mocap/decomposed_likelihood.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

#include "mocap/profile.h"

namespace mocap {

DecomposedLikelihood::DecomposedLikelihood(bool decompose, bool visibility_weights)
    : decompose_(decompose), visibility_weights_(visibility_weights) {}

DecomposedLikelihood::~DecomposedLikelihood() = default;

DecomposedLikelihood::Scratch::~Scratch() = default;

std::unique_ptr<DecomposedLikelihood::Scratch> DecomposedLikelihood::NewScratch() const {
  return std::make_unique<Scratch>();
}

void DecomposedLikelihood::BeginPose(Scratch*) const {}

void DecomposedLikelihood::PrepareSequence(const SequenceInput& sequence, const BodyModel& model) {
  model_ = &model;
  cameras_ = sequence.cameras;
  backgrounds_ = sequence.backgrounds;
  if (!sequence.masks.empty() && sequence.masks.size() != sequence.cameras.size()) {
    throw std::invalid_argument("PrepareSequence: " + std::to_string(sequence.masks.size()) +
                                " masks for " + std::to_string(sequence.cameras.size()) +
                                " cameras");
  }
  masks_ = sequence.masks;
  masks_.resize(cameras_.size());
  for (size_t c = 0; c < masks_.size(); ++c) {
    const cv::Mat& m = masks_[c];
    if (m.empty()) continue;
    if (m.type() != CV_8UC1 || m.cols != cameras_[c].width || m.rows != cameras_[c].height) {
      throw std::invalid_argument("PrepareSequence: the mask of camera " + std::to_string(c) +
                                  " is not a CV_8UC1 image of the camera's size (" +
                                  std::to_string(cameras_[c].width) + "x" +
                                  std::to_string(cameras_[c].height) + ")");
    }
  }
  num_links_ = static_cast<int>(model.links().size());
}

void DecomposedLikelihood::PrepareFrame(const FrameInput& frame, const State& prior) {
  profile::Scope scope("prepare");
  const int nc = static_cast<int>(cameras_.size());
  BeginFrame(nc);
  priors_.assign(nc, EdgePrior{});
  // The edge prior comes from the prior pose X-bar (§3.4), posed once for all cameras.
  Mesh prior_mesh;
  if (decompose_) model_->PoseMesh(prior, &prior_mesh);
  const Mesh* prior_mesh_or_null = decompose_ ? &prior_mesh : nullptr;
  // Cameras are independent: prepare them in parallel, each writing only its own state, so the
  // result does not depend on the schedule.
  tbb::parallel_for(
      0, nc, [&](int c) { PrepareCamera(c, frame.images[c], prior_mesh_or_null, &priors_[c]); });
  camera_weight_ = decompose_ ? CameraWeights(priors_, !visibility_weights_)
                              : Eigen::MatrixXd::Constant(num_links_, nc, 1.0 / nc);
}

bool DecomposedLikelihood::CameraPrior(int, const Mesh&, EdgePrior*) { return false; }

bool DecomposedLikelihood::UpdatePrior(const State& prior) {
  if (!decompose_ || priors_.size() != cameras_.size()) return false;
  profile::Scope scope("search/update_prior");
  const int nc = static_cast<int>(cameras_.size());
  Mesh prior_mesh;
  model_->PoseMesh(prior, &prior_mesh);
  std::vector<EdgePrior> priors(nc);
  std::vector<char> done(nc, 0);
  tbb::parallel_for(0, nc, [&](int c) { done[c] = CameraPrior(c, prior_mesh, &priors[c]); });
  if (std::find(done.begin(), done.end(), 0) != done.end()) return false;
  priors_ = std::move(priors);
  camera_weight_ = CameraWeights(priors_, !visibility_weights_);
  return true;
}

void DecomposedLikelihood::Evaluate(const std::vector<State>& poses, CostBatch* out) const {
  const int n = static_cast<int>(poses.size());
  out->total.setZero(n);
  out->link.setZero(decompose_ ? n : 0, decompose_ ? num_links_ : 0);
  // Each pose writes only its own row; each thread has its own scratch. A pose's cost is
  // computed the same way wherever it is in the batch and whichever thread takes it.
  tbb::parallel_for(tbb::blocked_range<int>(0, n), [&](const tbb::blocked_range<int>& range) {
    std::unique_ptr<Scratch>& s = scratch_.local();
    if (!s) s = NewScratch();
    for (int j = range.begin(); j != range.end(); ++j) EvaluateOne(poses[j], j, s.get(), out);
  });
}

void DecomposedLikelihood::EvaluateOne(const State& x, int j, Scratch* s, CostBatch* out) const {
  {
    profile::Scope scope("evaluate/pose_mesh");
    model_->PoseMesh(x, &s->mesh);
    BeginPose(s);  // e.g. face normals, shared by the cameras
  }
  const int nc = static_cast<int>(cameras_.size());
  s->link_cost.resize(num_links_);
  double total = 0;
  for (int c = 0; c < nc; ++c) {
    {
      profile::Scope scope("evaluate/camera");
      total += CameraCost(c, s, decompose_ ? s->link_cost.data() : nullptr);  // psi^c
    }
    if (!decompose_) continue;
    // Eq. (7), accumulated camera by camera.
    profile::Scope scope("evaluate/combine");
    for (int l = 0; l < num_links_; ++l) out->link(j, l) += camera_weight_(l, c) * s->link_cost[l];
  }
  out->total[j] = total / nc;  // Eq. (3): the mean over cameras
}

ObservationView DecomposedLikelihood::Observation(int c) const {
  ObservationView v;
  ObserveCamera(c, &v);
  if (decompose_) v.camera_weights = camera_weight_.col(c);
  return v;
}

void RefuseDecompositionOptionsWhenNotDecomposing(const ConfigReader& reader, bool decompose) {
  if (decompose) return;
  for (const char* key : {"temperature", "camera_weights"}) {
    if (reader.Has(key)) {
      throw ConfigError(reader.node().ChildPointer(key),
                        "applies only to the decomposition (decompose: true)");
    }
  }
}

void ReadForegroundOptions(ConfigReader* reader, ForegroundOptions* options) {
  ConfigReader& r = *reader;
  options->threshold = r.Double("foreground_threshold", options->threshold, 1, 255);
  const bool suppress = r.Choice("foreground_shadows", "keep", {"keep", "suppress"}) == "suppress";
  options->shadows = suppress ? ShadowHandling::kSuppress : ShadowHandling::kKeep;
  if (!suppress) {
    for (const char* key : {"foreground_shadow_alpha_low", "foreground_highlight_alpha_high",
                            "foreground_chroma_threshold"}) {
      if (r.Has(key)) {
        throw ConfigError(r.node().ChildPointer(key),
                          "applies only with foreground_shadows: \"suppress\"");
      }
    }
    return;
  }
  options->shadow_alpha_low =
      r.Double("foreground_shadow_alpha_low", options->shadow_alpha_low, 0.01, 0.99);
  options->highlight_alpha_high =
      r.Double("foreground_highlight_alpha_high", options->highlight_alpha_high, 1, 10);
  options->chroma_threshold =
      r.Double("foreground_chroma_threshold", options->chroma_threshold, 0, 442);
}

}  // namespace mocap
