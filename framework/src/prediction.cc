#include "mocap/prediction.h"

namespace mocap {

Prediction::~Prediction() = default;

namespace {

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
  void Reset(const State& initial) override { last_ = before_ = initial; }
  State Predict(const BodyModel& model) const override {
    State x = 2 * last_ - before_;
    model.ReflectIntoLimits(&x);
    return x;
  }
  void Update(const State& estimate) override {
    before_ = last_;
    last_ = estimate;
  }

 private:
  State last_, before_;
};

}  // namespace

const std::vector<std::string>& PredictionTypes() {
  static const std::vector<std::string> types{"constant_position", "constant_velocity"};
  return types;
}

std::unique_ptr<Prediction> CreatePrediction(const ConfigNode& block) {
  ConfigReader r(block);
  const std::string type = r.Choice("type", "constant_position", PredictionTypes());
  r.Finish();
  if (type == "constant_velocity") return std::make_unique<ConstantVelocity>();
  return std::make_unique<ConstantPosition>();
}

}  // namespace mocap
