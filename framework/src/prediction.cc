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
  explicit ConstantVelocity(double damping) : damping_(damping) {}
  void Reset(const State& initial) override { last_ = before_ = initial; }
  State Predict(const BodyModel& model) const override {
    // 2 X_{t-1} - X_{t-2} exactly when undamped (the same bits as before damping existed).
    State x =
        damping_ == 1.0 ? State(2 * last_ - before_) : State(last_ + damping_ * (last_ - before_));
    model.ReflectIntoLimits(&x);
    return x;
  }
  void Update(const State& estimate) override {
    before_ = last_;
    last_ = estimate;
  }

 private:
  double damping_ = 1.0;
  State last_, before_;
};

}  // namespace

const std::vector<std::string>& PredictionTypes() {
  static const std::vector<std::string> types{"constant_position", "constant_velocity",
                                              "damped_velocity"};
  return types;
}

std::unique_ptr<Prediction> CreatePrediction(const ConfigNode& block) {
  ConfigReader r(block);
  const std::string type = r.Choice("type", "constant_position", PredictionTypes());
  double damping = 1.0;
  if (type == "damped_velocity") {
    damping = r.Double("damping", 0.5, 0, 1);
  } else if (r.Has("damping")) {
    throw ConfigError(block.ChildPointer("damping"), "applies to damped_velocity only");
  }
  r.Finish();
  if (type != "constant_position") return std::make_unique<ConstantVelocity>(damping);
  return std::make_unique<ConstantPosition>();
}

}  // namespace mocap
