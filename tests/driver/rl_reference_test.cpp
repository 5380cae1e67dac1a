// The reference policies of `driver rl` (rl_reference.hpp) on flows with known answers: the lift
// phase read from the taps, the phase-locked slalom on a wake whose best start phase is known,
// the follower on the synthetic wake behind a moving obstacle (the best lag is the wake's), and
// the settings that must fail before any flow is made.
#include "driver/stages/rl_reference.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "driver/core/manifest.hpp"
#include "driver/core/run_files.hpp"
#include "driver/fluid/flow_factory.hpp"
#include "driver/stages/rl.hpp"
#include "driver/stages/rl_run.hpp"
#include "learning/perception_net.h"
#include "learning/state_dict.h"
#include "tests/driver/stage_inputs.hpp"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

constexpr int kTaps = 200;

// Taps whose integrated lift is `cl` (p_i = cl / pi sin theta_i; pressureCoefficientsFromTaps
// sums p_i sin theta_i 2 pi / n) and whose drag part is 0.5 (p_i += 0.5 / pi cos theta_i).
std::vector<double> tapsWithLift(double cl) {
  std::vector<double> p(kTaps);
  for (int i = 0; i < kTaps; ++i) {
    const double theta = 2 * M_PI * i / kTaps;
    p[size_t(i)] = cl / M_PI * std::sin(theta) + 0.5 / M_PI * std::cos(theta);
  }
  return p;
}

TEST(LiftPhase, ReadsThePhaseOfTheTapsLift) {
  const double frequency = 0.147, w = 2 * M_PI * frequency;
  for (double phase : {0.0, 1.0, -2.0, 3.1, -3.1}) {
    learning::Mat<float> window(kTaps, 100);
    for (int k = 0; k < 100; ++k) {
      const double t = (k - 99) * 0.1;  // the last frame at t = 0
      const std::vector<double> p = tapsWithLift(0.2 + 0.7 * std::cos(w * t + phase));
      for (int i = 0; i < kTaps; ++i) window(i, k) = float(p[size_t(i)]);
    }
    const double read = liftPhase(window, frequency, 0.1);
    EXPECT_NEAR(std::remainder(read - phase, 2 * M_PI), 0.0, 1e-4) << "phase " << phase;
  }
}

TEST(FollowerMove, MovesTowardsTheGainTimesTheEstimateAtMostTheSpeedCap) {
  ReferencePolicyConfig c;
  c.holdTime = 1, c.gain = 0.5, c.speedMax = 0.2;
  AgentMove m = followerMove(0.0, 0.3, c);  // target 0.15, within reach 0.2
  EXPECT_DOUBLE_EQ(m.yTarget, 0.15);
  EXPECT_DOUBLE_EQ(m.duration, 1.0);
  m = followerMove(0.0, 1.0, c);  // target 0.5, reach 0.2
  EXPECT_DOUBLE_EQ(m.yTarget, 0.2);
  m = followerMove(0.1, -1.0, c);  // target -0.5: 0.2 down
  EXPECT_DOUBLE_EQ(m.yTarget, 0.1 - 0.2);
  c.gain = 3, c.speedMax = 10;
  EXPECT_DOUBLE_EQ(followerMove(0.0, 0.9, c).yTarget, 1.0);  // clamped to the channel's [-1, 1]
}

// A wake whose lift, on the taps, is cos(w t) whatever the agent does, and whose drag rewards
// slalom moves that start at lift phase kBestPhase: a move (|dy| > 0) started at phase psi costs
// 0.5 - 0.3 cos(psi - kBestPhase) on every sample, a hold 0.5. The best phase-aware slalom
// reaches 0.2 per move; an open-loop one whose period is not locked to the lift averages 0.5.
constexpr double kBestPhase = 2.0;
class PhaseWake : public FluidEnvironment {
 public:
  static constexpr double kFrequency = 0.147;
  std::vector<Sample> reset() override { return {}; }
  std::vector<Sample> step(const AgentMove& move) override {
    const long steps = std::max(1L, std::lround(move.duration / 0.1));
    const double psi = 2 * M_PI * kFrequency * time_;
    const bool slalom = std::abs(move.yTarget - y_) > 1e-12;
    if (slalom) moveStartPhases.push_back(psi);
    const double cd = slalom ? 0.5 - 0.3 * std::cos(psi - kBestPhase) : 0.5;
    std::vector<Sample> out;
    for (long k = 1; k <= steps; ++k) out.push_back(sampleAt(index_ + k, cd));
    index_ += steps;
    time_ = double(index_) * 0.1;
    y_ = move.yTarget;
    return out;
  }
  void restoreState(double) override {}
  double time() const override { return time_; }
  double agentY() const override { return y_; }
  void close() override {}
  Sample sampleAt(long index, double cd) const {
    Sample s;
    s.time = double(index) * 0.1;
    s.agentY = y_, s.agentCd = cd;
    s.agentCl = std::cos(2 * M_PI * kFrequency * s.time);
    s.p = tapsWithLift(s.agentCl);
    return s;
  }
  std::vector<double> moveStartPhases;

 private:
  long index_ = 0;
  double time_ = 0, y_ = 0;
};

// Plays `episodes` x 10 decisions of `encoder` on the phase wake; returns the mean Cd of its
// slalom moves (the holds excluded) and leaves the moves' start phases in `wake`.
double slalomMoveCd(const std::string& encoder, const ReferencePolicyConfig& reference,
                    PhaseWake& wake, int episodes = 6) {
  RlConfig c = rlPreset("reduced");
  c.actionsPerEpisode = 10;
  c.reference = reference;
  EnvState s;
  s.frames.window = 100;
  for (const Sample& sample : wake.step({0.0, 10.0})) s.frames.push(sample.p);
  const auto policy = makeReferencePolicy(encoder, reference, {}, kTaps);
  const MoveChooser choose = [&](const DecisionState& d) { return policy->decide(d); };
  double sum = 0;
  int moves = 0;
  for (int e = 0; e < episodes; ++e) {
    EpisodeRecord r;
    std::vector<learning::Transition> trajectory;
    playEpisode(wake, c, {}, s, r, trajectory, choose);
    for (size_t a = 0; a < r.actions.size(); ++a) {
      const json& action = r.actions[a];
      if (std::abs(action.at("y_target").get<double>() - action.at("y_from").get<double>()) > 1e-12)
        sum += action.at("reward_parts").at("drag").get<double>(), ++moves;
    }
  }
  EXPECT_GT(moves, 10) << encoder;
  return sum / std::max(1, moves);
}

TEST(PhaseLocked, StartsEveryMoveAtItsPhaseAndReachesTheWakesPhaseAwareOptimum) {
  ReferencePolicyConfig reference;
  reference.amplitude = 0.5, reference.period = 4.0,
  reference.liftFrequency = PhaseWake::kFrequency;
  reference.phaseTolerance = 0.1;
  reference.phase = kBestPhase;
  PhaseWake locked;
  const double best = slalomMoveCd("phaseLocked", reference, locked);
  // Within the tolerance (0.1 units = 0.092 rad) of the phase: 0.5 - 0.3 cos(0.092) = 0.2013.
  EXPECT_LT(best, 0.202);
  for (double psi : locked.moveStartPhases)
    EXPECT_LT(std::abs(std::remainder(psi - kBestPhase, 2 * M_PI)), 0.1) << psi;

  reference.phase = kBestPhase + M_PI;  // the worst phase: 0.8
  PhaseWake worst;
  EXPECT_GT(slalomMoveCd("phaseLocked", reference, worst), 0.79);

  // The open-loop slalom of the same moves is blind to the phase: about the phase average, 0.5.
  PhaseWake blind;
  const double periodic = slalomMoveCd("periodic", reference, blind, 12);
  EXPECT_NEAR(periodic, 0.5, 0.06);
  EXPECT_LT(best, periodic - 0.25);
}

double meanCdOver(const std::vector<json>& log) {
  double sum = 0;
  for (const json& line : log) sum += line.at("mean_cd").get<double>();
  return sum / double(log.size());
}

// The synthetic wake behind a randomly moving obstacle: Cd = 0.35 + 0.5 (y - y_o(t - 5))^2 + a
// wiggle, so the follower at lag 5 and gain 1 reaches ~0.35 and any other lag or a held agent is
// worse. The same flow times for every setting (stopTime), each in its own folder (--run-name).
TEST(Follower, AtTheWakesTrueLagReachesTheStateAwareOptimumOfTheSyntheticWake) {
  TempFolder dir;
  const std::string out = dir.path() + "/out";
  const auto run = [&](const std::string& encoder, const std::string& name, const json& reference) {
    const json config = {{"window", 10},
                         {"developTime", 20},
                         {"episodes", 1000},
                         {"actionsPerEpisode", 10},
                         {"obstacleMode", "random"},
                         {"obstacleSeed", 3},
                         {"stopTime", 80},
                         {"reference", reference}};
    const std::string path = dir.path() + "/" + name + ".json";
    std::ofstream(path) << config.dump();
    RlOptions o = syntheticRlOptions(out, path);
    o.encoders = {encoder};
    o.runName = name;
    runRl(o);
    return readJsonLines(out + "/" + name + "/log.jsonl");
  };
  const json fast = {{"holdTime", 0.5}, {"speedMax", 2.0}, {"gain", 1.0}};
  json atLag5 = fast, atLag2 = fast, atLag9 = fast, halfGain = fast;
  atLag5["lag"] = 5.0, atLag2["lag"] = 2.0, atLag9["lag"] = 9.0;
  halfGain["lag"] = 5.0, halfGain["gain"] = 0.5;
  const std::vector<json> best = run("follower", "follower-L5", atLag5);
  const std::vector<json> early = run("follower", "follower-L2", atLag2);
  const std::vector<json> late = run("follower", "follower-L9", atLag9);
  const std::vector<json> weak = run("follower", "follower-k0.5", halfGain);
  const std::vector<json> held = run("static", "static-0", {{"y", 0.0}});

  // The same flow times: from the developed flow at t = 20 to the first episode end after 80
  // (10 decisions of 0.5 or 1 unit an episode).
  for (const auto* log : {&best, &early, &late, &weak, &held}) {
    EXPECT_DOUBLE_EQ(log->front().at("t_start").get<double>(), 20.0);
    EXPECT_GE(log->back().at("t_end").get<double>(), 80.0 - 1e-9);
    EXPECT_LT((*log)[log->size() - 2].at("t_end").get<double>(), 80.0 - 1e-9);
  }
  EXPECT_EQ(best.size(), 12u);  // 60 units in episodes of 5
  EXPECT_LT(meanCdOver(best), 0.36);
  for (const auto* other : {&early, &late, &weak, &held})
    EXPECT_GT(meanCdOver(*other), meanCdOver(best) + 0.005);

  // The samples carry the obstacle's y: the trajectory the factory writes cases with.
  FlowSpec spec;
  spec.environment = "synthetic", spec.obstacleMode = "random", spec.obstacleSeed = 3;
  const auto obstacle = FlowFactory(spec).obstaclePosition();
  const std::vector<json> trajectory = readJsonLines(out + "/follower-L5/trajectory.jsonl");
  const std::vector<double> t = trajectory.at(3).at("time"), yo = trajectory.at(3).at("obstacle_y");
  ASSERT_EQ(t.size(), yo.size());
  for (size_t k = 0; k < t.size(); k += 7) EXPECT_NEAR(yo[k], obstacle(t[k]), 1e-12);
  EXPECT_EQ(trajectory.at(3).at("agent_cl").size(), t.size());

  // A run that reached its stop time is finished: --resume adds nothing.
  RlOptions again = syntheticRlOptions(out, dir.path() + "/follower-L5.json");
  again.encoders = {"follower"}, again.runName = "follower-L5", again.resume = true;
  runRl(again);
  EXPECT_EQ(readJsonLines(out + "/follower-L5/log.jsonl").size(), 12u);
}

TEST(PerceptionFollower, FollowsItsModelsEstimateAndBadWeightsFailBeforeAnyFlowIsMade) {
  TempFolder dir;
  // A perception model: the study's architecture with a linear `perception` head.
  learning::PerceptionConfig arch;
  arch.heads = {};
  learning::PerceptionNet<float> net(arch, 5);
  net.add_head({"perception", {1}, learning::Activation::kReLU}, 6);
  const std::string weights = dir.path() + "/model.json";
  learning::save_weights(weights, net);

  ReferencePolicyConfig reference;
  reference.weights = weights, reference.gain = 1, reference.speedMax = 10, reference.holdTime = 1;
  const auto policy = makeReferencePolicy("perceptionFollower", reference, {}, kTaps);
  learning::Mat<float> window(kTaps, 100);
  for (int k = 0; k < 100; ++k) {
    const std::vector<double> p = tapsWithLift(std::sin(0.3 * k));
    for (int i = 0; i < kTaps; ++i) window(i, k) = float(p[size_t(i)]);
  }
  const learning::Mat<float> estimate =
      net.head_infer("perception", net.hidden_infer(learning::stack_windows<float>({window})));
  const AgentMove move = policy->decide({10.0, 0.0, &window, 0.1});
  EXPECT_NEAR(move.yTarget, std::clamp(double(estimate(0, 0)), -1.0, 1.0), 1e-6);
  // A model trained on standardised labels: its output is de-standardised (y std + mean).
  net.label_standardisation.mean = learning::Vec<float>::Constant(1, 0.25f);
  net.label_standardisation.std = learning::Vec<float>::Constant(1, 0.5f);
  learning::save_weights(weights, net);
  const auto standardised = makeReferencePolicy("perceptionFollower", reference, {}, kTaps);
  EXPECT_NEAR(standardised->decide({10.0, 0.0, &window, 0.1}).yTarget,
              std::clamp(0.5 * double(estimate(0, 0)) + 0.25, -1.0, 1.0), 1e-6);

  // Missing, absent and mismatched weights are config errors naming the file, before the
  // developed flow is made.
  const std::string out = dir.path() + "/out";
  const auto fails = [&](const json& referenceConfig) {
    const std::string path = dir.path() + "/pf.json";
    std::ofstream(path)
        << json{{"window", 10}, {"developTime", 2}, {"reference", referenceConfig}}.dump();
    RlOptions o = syntheticRlOptions(out, path);
    o.encoders = {"perceptionFollower"};
    return errorOf([&] { runRl(o); });
  };
  EXPECT_NE(fails(json::object()).find("needs reference.weights"), std::string::npos);
  EXPECT_NE(fails({{"weights", dir.path() + "/none.json"}}).find("none.json: no such file"),
            std::string::npos);
  learning::PerceptionConfig small = arch;
  small.taps = 100;
  learning::PerceptionNet<float> hundred(small, 1);
  hundred.add_head({"perception", {1}, learning::Activation::kReLU}, 2);
  learning::save_weights(dir.path() + "/taps100.json", hundred);
  const std::string mismatch = fails({{"weights", dir.path() + "/taps100.json"}});
  EXPECT_NE(mismatch.find("taps100.json is a model of 100 taps"), std::string::npos) << mismatch;
  learning::PerceptionNet<float> headless(arch, 1);
  learning::save_weights(dir.path() + "/headless.json", headless);
  EXPECT_NE(fails({{"weights", dir.path() + "/headless.json"}}).find("has no 'perception' head"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(out + "/developed"));
}

// A weights file that is not one, or one of other taps, is refused naming it before the run's
// folder or its developed flow exists.
TEST(RlReferences, BadWeightsAreRefusedNamingTheFileBeforeAnyFolderIsMade) {
  TempFolder dir;
  const std::string notWeights = dir.path() + "/notes.json";
  std::ofstream(notWeights) << json{{"hello", 1}}.dump();
  learning::PerceptionConfig small;
  small.taps = 100;
  learning::PerceptionNet<float> hundred(small, 1);
  const std::string taps100 = dir.path() + "/taps100.json";
  learning::save_weights(taps100, hundred);
  for (const std::string& weights : {notWeights, taps100}) {
    RlOptions o = syntheticRlOptions(dir.path() + "/out", "");
    o.encoders = {"pretrained"};
    o.weights = weights;
    const std::string error = errorOf([&] { runRl(o); });
    EXPECT_NE(error.find(weights), std::string::npos) << error;
    EXPECT_FALSE(fs::exists(dir.path() + "/out")) << error;
  }
  RlOptions o = syntheticRlOptions(dir.path() + "/out", "");
  o.encoders = {"pretrained"};
  o.weights = taps100;
  EXPECT_NE(errorOf([&] { runRl(o); }).find("is a model of 100 taps, the flow has 200"),
            std::string::npos);
}

TEST(RlReferences, UnknownEncodersAndBadRunNamesAreRefusedNamingTheChoices) {
  TempFolder dir;
  RlOptions o = syntheticRlOptions(dir.path() + "/out", "");
  o.encoders = {"slalom"};
  const std::string unknown = errorOf([&] { runRl(o); });
  EXPECT_NE(unknown.find("phaseLocked, follower, perceptionFollower, not 'slalom'"),
            std::string::npos)
      << unknown;
  o.encoders = {"static", "periodic"};
  o.runName = "both";
  EXPECT_NE(errorOf([&] { runRl(o); }).find("--run-name names one run"), std::string::npos);
  o.encoders = {"static"};
  o.runName = "developed";
  EXPECT_NE(errorOf([&] { runRl(o); }).find("other than 'developed'"), std::string::npos);
}

}  // namespace
}  // namespace perceptfoam
