#include "driver/stages/rl_reference.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "driver/core/config_schema.hpp"
#include "driver/core/sample_file.hpp"
#include "learning/perception_net.h"
#include "learning/state_dict.h"
#include "learning/window_batch.h"

namespace perceptfoam {

const std::vector<std::string>& referencePolicyNames() {
  static const std::vector<std::string> names = {"stationary",        "random",      "static",
                                                 "periodic",          "phaseLocked", "follower",
                                                 "perceptionFollower"};
  return names;
}

bool isReferencePolicy(const std::string& encoder) {
  const auto& names = referencePolicyNames();
  return std::find(names.begin(), names.end(), encoder) != names.end();
}

bool isMovePolicy(const std::string& encoder) {
  return isReferencePolicy(encoder) && encoder != "stationary" && encoder != "random";
}

double liftPhase(const learning::Mat<float>& window, double frequency, double sampleInterval) {
  const Eigen::Index frames = window.cols();
  if (frames < 3) throw std::invalid_argument("liftPhase: a window of fewer than 3 frames");
  const double w = 2 * M_PI * frequency;
  Eigen::MatrixXd design(frames, 3);
  Eigen::VectorXd lift(frames);
  std::vector<double> p(size_t(window.rows()));
  for (Eigen::Index k = 0; k < frames; ++k) {
    for (Eigen::Index i = 0; i < window.rows(); ++i) p[size_t(i)] = window(i, k);
    const double t = double(k - (frames - 1)) * sampleInterval;
    design(k, 0) = 1, design(k, 1) = std::cos(w * t), design(k, 2) = std::sin(w * t);
    lift(k) = pressureCoefficientsFromTaps(p).cl;
  }
  const Eigen::Vector3d fit = design.colPivHouseholderQr().solve(lift);
  // b cos(wt) + c sin(wt) = r cos(wt - atan2(c, b)): the phase at t = 0 is -atan2(c, b).
  double phase = -std::atan2(fit(2), fit(1));
  if (phase <= -M_PI) phase += 2 * M_PI;
  return phase;
}

AgentMove followerMove(double y, double estimate, const ReferencePolicyConfig& c) {
  const double target = std::clamp(c.gain * estimate, -1.0, 1.0);
  const double reach = c.speedMax * c.holdTime;
  AgentMove move;
  move.yTarget = y + std::clamp(target - y, -reach, reach);
  move.duration = c.holdTime;
  return move;
}

namespace {

// Moves to y and holds it.
class StaticPolicy : public ReferencePolicy {
 public:
  explicit StaticPolicy(const ReferencePolicyConfig& c) : c_(c) {}
  AgentMove decide(const DecisionState&) override { return {c_.y, c_.holdTime}; }

 private:
  ReferencePolicyConfig c_;
};

// The slalom's next extreme: across the centreline from y (from y = 0: the +y side).
double slalomTarget(double y, double amplitude) { return y > 0 ? -amplitude : amplitude; }

class PeriodicPolicy : public ReferencePolicy {
 public:
  explicit PeriodicPolicy(const ReferencePolicyConfig& c) : c_(c) {}
  AgentMove decide(const DecisionState& s) override {
    return {slalomTarget(s.agentY, c_.amplitude), c_.period / 2};
  }

 private:
  ReferencePolicyConfig c_;
};

// The slalom's moves, each started at the chosen lift phase; until then the agent holds where it
// is. Stateless (every decision reads the phase anew), so a resumed run decides the same.
class PhaseLockedPolicy : public ReferencePolicy {
 public:
  explicit PhaseLockedPolicy(const ReferencePolicyConfig& c) : c_(c) {}
  AgentMove decide(const DecisionState& s) override {
    const double now = liftPhase(*s.window, c_.liftFrequency, s.sampleInterval);
    const double period = 1 / c_.liftFrequency;
    double ahead = std::fmod(c_.phase - now, 2 * M_PI);
    if (ahead < 0) ahead += 2 * M_PI;
    const double wait = ahead / (2 * M_PI) * period;
    if (wait <= c_.phaseTolerance || wait >= period - c_.phaseTolerance)
      return {slalomTarget(s.agentY, c_.amplitude), c_.period / 2};
    // A hold up to the phase, on the sample grid (at least one sample).
    return {s.agentY,
            std::max(s.sampleInterval, std::round(wait / s.sampleInterval) * s.sampleInterval)};
  }

 private:
  ReferencePolicyConfig c_;
};

// Towards gain y_obstacle(t + holdTime - lag): the obstacle's position `lag` units before the
// move ends, read from the case's trajectory (privileged).
class FollowerPolicy : public ReferencePolicy {
 public:
  FollowerPolicy(const ReferencePolicyConfig& c, ObstaclePosition obstacle)
      : c_(c), obstacle_(std::move(obstacle)) {}
  AgentMove decide(const DecisionState& s) override {
    return followerMove(s.agentY, obstacle_(s.time + c_.holdTime - c_.lag), c_);
  }

 private:
  ReferencePolicyConfig c_;
  ObstaclePosition obstacle_;
};

// The follower's controller on a perception model's estimate of the obstacle's y from the window
// (in label units: de-standardised with the file's label standardisation when it has one).
class PerceptionFollowerPolicy : public ReferencePolicy {
 public:
  PerceptionFollowerPolicy(const ReferencePolicyConfig& c, int taps) : c_(c) {
    const std::string& path = c_.weights;
    if (path.empty())
      throw ConfigError(
          "rl: --encoder perceptionFollower needs reference.weights (a `driver perceive` "
          "weights file) in the config");
    if (!std::filesystem::exists(path))
      throw ConfigError("rl: reference.weights " + path + ": no such file");
    net_ = std::make_unique<learning::PerceptionNet<float>>(
        learning::load_perception_net<float>(path));
    if (net_->config().taps != taps)
      throw ConfigError("rl: reference.weights " + path + " is a model of " +
                        std::to_string(net_->config().taps) + " taps, the flow has " +
                        std::to_string(taps));
    if (!net_->has_head(kHead))
      throw ConfigError("rl: reference.weights " + path + " has no '" + kHead +
                        "' head: it is not a `driver perceive` weights file");
    // In label units: the file's label standardisation when it has one (driver perceive writes
    // it), else the head's outputs are taken as they are.
    const learning::Standardisation<float>& labels = net_->label_standardisation;
    if (labels.mean.size() > 0) labelMean_ = labels.mean(0), labelStd_ = labels.std(0);
  }
  AgentMove decide(const DecisionState& s) override {
    const auto batch = learning::stack_windows<float>({*s.window});
    const learning::Mat<float> y = net_->head_infer(kHead, net_->hidden_infer(batch));
    return followerMove(s.agentY, double(y(0, 0)) * labelStd_ + labelMean_, c_);
  }

 private:
  static constexpr const char* kHead = "perception";
  ReferencePolicyConfig c_;
  std::unique_ptr<learning::PerceptionNet<float>> net_;
  double labelMean_ = 0, labelStd_ = 1;
};

}  // namespace

std::unique_ptr<ReferencePolicy> makeReferencePolicy(const std::string& encoder,
                                                     const ReferencePolicyConfig& config,
                                                     const ObstaclePosition& obstacle, int taps) {
  if (encoder == "static") return std::make_unique<StaticPolicy>(config);
  if (encoder == "periodic") return std::make_unique<PeriodicPolicy>(config);
  if (encoder == "phaseLocked") return std::make_unique<PhaseLockedPolicy>(config);
  if (encoder == "follower") return std::make_unique<FollowerPolicy>(config, obstacle);
  if (encoder == "perceptionFollower")
    return std::make_unique<PerceptionFollowerPolicy>(config, taps);
  throw std::invalid_argument("makeReferencePolicy: '" + encoder + "' is not a move policy");
}

}  // namespace perceptfoam
