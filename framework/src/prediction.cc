#include "mocap/prediction.h"

#include <cmath>

namespace mocap {

Prediction::~Prediction() = default;

namespace {

// The model's index of the i-th name of a prediction's "links"; an unknown name is an error at
// its entry of the list.
int ListedLink(const BodyModel& model, const std::vector<std::string>& links, size_t i,
               const std::string& pointer) {
  const int l = model.LinkIndex(links[i]);
  if (l < 0) {
    throw ConfigError(pointer + "/" + std::to_string(i),
                      "the model has no link \"" + links[i] + "\"");
  }
  return l;
}

class ConstantPosition final : public Prediction {
 public:
  void Reset(const State& initial) override { last_ = initial; }
  State Predict(const BodyModel& model) const override {
    State x = last_;
    model.ReflectIntoLimits(&x);
    return x;
  }
  void Update(const State& estimate) override { last_ = estimate; }

 private:
  State last_;
};

class ConstantVelocity final : public Prediction {
 public:
  ConstantVelocity(double damping, std::vector<std::string> links, std::string links_pointer)
      : damping_(damping), links_(std::move(links)), links_pointer_(std::move(links_pointer)) {}
  void Reset(const State& initial) override { last_ = before_ = initial; }
  State Predict(const BodyModel& model) const override {
    // 2 X_{t-1} - X_{t-2} exactly when undamped (the same bits as before damping existed).
    State x =
        damping_ == 1.0 ? State(2 * last_ - before_) : State(last_ + damping_ * (last_ - before_));
    // A heading that crossed +-pi between the two frames moved by the short way round, not by
    // nearly a full turn.
    for (int d = 0; d < x.size(); ++d) {
      if (model.FullTurn(d) && std::fabs(last_[d] - before_[d]) > M_PI) {
        x[d] = last_[d] + damping_ * model.Difference(d, last_[d], before_[d]);
      }
    }
    if (!links_.empty()) {
      // Only the listed links' blocks move on; every other block stays where it was.
      State moved = x;
      x = last_;
      for (size_t i = 0; i < links_.size(); ++i) {
        const LinkInfo& info = model.links()[ListedLink(model, links_, i, links_pointer_)];
        x.segment(info.dof_offset, info.dof_count) = moved.segment(info.dof_offset, info.dof_count);
      }
    }
    model.ReflectIntoLimits(&x);
    return x;
  }
  void Update(const State& estimate) override {
    before_ = last_;
    last_ = estimate;
  }

 private:
  double damping_ = 1.0;
  std::vector<std::string> links_;  // empty: all
  std::string links_pointer_;
  State last_, before_;
};

class Mixture final : public Prediction {
 public:
  explicit Mixture(std::vector<std::unique_ptr<Prediction>> of) : of_(std::move(of)) {}
  void Reset(const State& initial) override {
    for (auto& p : of_) p->Reset(initial);
  }
  State Predict(const BodyModel& model) const override { return of_.front()->Predict(model); }
  void Update(const State& estimate) override {
    for (auto& p : of_) p->Update(estimate);
  }
  std::vector<State> Hypotheses(const BodyModel& model) const override {
    std::vector<State> out;
    for (const auto& p : of_) out.push_back(p->Predict(model));
    return out;
  }

 private:
  std::vector<std::unique_ptr<Prediction>> of_;
};

}  // namespace

const std::vector<std::string>& PredictionTypes() {
  static const std::vector<std::string> types{"constant_position", "constant_velocity",
                                              "damped_velocity", "mixture"};
  return types;
}

std::unique_ptr<Prediction> CreatePrediction(const ConfigNode& block, const BodyModel* model) {
  ConfigReader r(block);
  const std::string type = r.Choice("type", "constant_position", PredictionTypes());
  if (type == "mixture") {
    const ConfigNode list = r.Child("of");
    if (!list.json().is_array() || list.json().size() < 2) {
      list.Fail("must be a list of at least two prediction blocks");
    }
    r.Finish();
    std::vector<std::unique_ptr<Prediction>> of;
    for (size_t i = 0; i < list.json().size(); ++i) {
      const ConfigNode item(list.json()[i], list.pointer() + "/" + std::to_string(i));
      if (item.json().is_object() && item.json().value("type", "") == "mixture") {
        throw ConfigError(item.ChildPointer("type"), "a mixture's components are not mixtures");
      }
      of.push_back(CreatePrediction(item, model));
    }
    return std::make_unique<Mixture>(std::move(of));
  }
  double damping = 1.0;
  if (type == "damped_velocity") {
    damping = r.Double("damping", 0.5, 0, 1);
  } else if (r.Has("damping")) {
    throw ConfigError(block.ChildPointer("damping"), "applies to damped_velocity only");
  }
  std::vector<std::string> links;
  const ConfigNode list = r.Child("links");
  if (!list.json().is_null()) {
    if (type == "constant_position") list.Fail("applies to the velocity predictions only");
    if (!list.json().is_array() || list.json().empty()) list.Fail("must be a list of link names");
    for (size_t i = 0; i < list.json().size(); ++i) {
      if (!list.json()[i].is_string()) {
        throw ConfigError(list.pointer() + "/" + std::to_string(i), "must be a link name");
      }
      links.push_back(list.json()[i].get<std::string>());
    }
  }
  r.Finish();
  for (size_t i = 0; model != nullptr && i < links.size(); ++i) {
    ListedLink(*model, links, i, list.pointer());
  }
  if (type != "constant_position") {
    return std::make_unique<ConstantVelocity>(damping, std::move(links), list.pointer());
  }
  return std::make_unique<ConstantPosition>();
}

}  // namespace mocap
