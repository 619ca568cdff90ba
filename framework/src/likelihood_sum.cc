#include "mocap/likelihood_sum.h"

#include <stdexcept>

namespace mocap {

SumLikelihood::SumLikelihood(std::shared_ptr<Likelihood> primary, std::vector<Term> terms)
    : primary_(std::move(primary)), terms_(std::move(terms)) {
  if (!primary_) throw std::invalid_argument("SumLikelihood: no primary likelihood");
  for (const Term& t : terms_) {
    if (!t.second || !(t.first >= 0)) {
      throw std::invalid_argument("SumLikelihood: a term needs a likelihood and a weight >= 0");
    }
  }
}

SumLikelihood::~SumLikelihood() = default;

void SumLikelihood::PrepareSequence(const SequenceInput& sequence, const BodyModel& model) {
  primary_->PrepareSequence(sequence, model);
  for (Term& t : terms_) t.second->PrepareSequence(sequence, model);
}

void SumLikelihood::PrepareFrame(const FrameInput& frame, const State& prior) {
  primary_->PrepareFrame(frame, prior);
  for (Term& t : terms_) t.second->PrepareFrame(frame, prior);
}

bool SumLikelihood::UpdatePrior(const State& prior) {
  bool any = primary_->UpdatePrior(prior);
  for (Term& t : terms_) any = t.second->UpdatePrior(prior) || any;
  return any;
}

void SumLikelihood::Evaluate(const std::vector<State>& poses, CostBatch* out) const {
  primary_->Evaluate(poses, out);
  const bool links = decomposable();
  if (!links) out->link.resize(static_cast<Eigen::Index>(poses.size()), 0);
  CostBatch term;
  for (const Term& t : terms_) {
    t.second->Evaluate(poses, &term);
    out->total += t.first * term.total;
    if (links) out->link += t.first * term.link;
  }
}

bool SumLikelihood::decomposable() const {
  if (!primary_->decomposable()) return false;
  for (const Term& t : terms_) {
    if (!t.second->decomposable()) return false;
  }
  return true;
}

bool SumLikelihood::provides_distance_transforms() const {
  return primary_->provides_distance_transforms();
}

ObservationView SumLikelihood::Observation(int c) const { return primary_->Observation(c); }

std::vector<LikelihoodTermSpec> ReadLikelihoodTerms(const ConfigNode& add) {
  if (!add.json().is_array() || add.json().empty()) {
    add.Fail("must be a non-empty list of likelihood terms {\"type\": ..., \"weight\": ...}");
  }
  static const Json kNoOptions = Json::object();
  std::vector<LikelihoodTermSpec> out;
  for (size_t i = 0; i < add.json().size(); ++i) {
    const ConfigNode entry(add.json()[i], add.pointer() + "/" + std::to_string(i));
    if (!entry.json().is_object()) entry.Fail("must be an object {\"type\": ..., \"weight\": ...}");
    ConfigReader r(entry);
    const ConfigNode type = r.Require("type");
    if (!type.json().is_string()) type.Fail("must be a string naming a likelihood plugin");
    const double weight = r.Double("weight", 1.0, 0, 1e6);
    const ConfigNode options = r.Child("options");
    r.Finish();
    out.push_back({type.json().get<std::string>(), weight,
                   options.json().is_null() ? ConfigNode(kNoOptions, options.pointer()) : options,
                   type.pointer()});
  }
  return out;
}

}  // namespace mocap
