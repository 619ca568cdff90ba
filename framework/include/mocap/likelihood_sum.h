// A likelihood that adds further weighted terms to a primary one: psi = psi_0 + sum_k w_k psi_k,
// and per link phi_l = phi_0,l + sum_k w_k phi_k,l (each term's own Eqs. 4-7). The manifest's
// /likelihood/add lists the terms, e.g. [{"type": "silhouette", "weight": 1}] beside ocm: the
// silhouette's uncovered foreground grows and shrinks with every pixel of a limb it misses,
// where the chamfer term saturates once a limb is farther than its robust scale from its edges.
// The observation (foreground, fragments, distance transforms) is the primary term's.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "mocap/config.h"
#include "mocap/likelihood.h"

namespace mocap {

class SumLikelihood final : public Likelihood {
 public:
  using Term = std::pair<double, std::shared_ptr<Likelihood>>;  // weight, likelihood
  SumLikelihood(std::shared_ptr<Likelihood> primary, std::vector<Term> terms);
  ~SumLikelihood() override;

  void PrepareSequence(const SequenceInput& sequence, const BodyModel& model) override;
  void PrepareFrame(const FrameInput& frame, const State& prior) override;
  // Relabels every term that can; false when none could.
  bool UpdatePrior(const State& prior) override;
  void Evaluate(const std::vector<State>& poses, CostBatch* out) const override;
  // Per-link costs only when every term gives them.
  bool decomposable() const override;
  bool provides_distance_transforms() const override;
  ObservationView Observation(int c) const override;

 private:
  std::shared_ptr<Likelihood> primary_;
  std::vector<Term> terms_;
};

// One entry of /likelihood/add: {"type": plugin, "weight": w (1), "options": {...}}.
struct LikelihoodTermSpec {
  std::string type;
  double weight = 1.0;
  ConfigNode options;
  std::string type_pointer;  // e.g. "/likelihood/add/0/type"
};
// Reads /likelihood/add (a non-empty list of terms); errors name the entry's JSON path.
std::vector<LikelihoodTermSpec> ReadLikelihoodTerms(const ConfigNode& add);

}  // namespace mocap
