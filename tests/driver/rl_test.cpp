// `driver rl` without a solver: the action mapping of docs/paper.md section 6, config errors, PPO
// learning on the synthetic drag landscape, and checkpoint + resume giving the uninterrupted
// learning curve.
#include "driver/stages/rl.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "driver/core/manifest.hpp"
#include "driver/core/process.hpp"
#include "driver/fluid/case_config.hpp"
#include "driver/fluid/synthetic_environment.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/perception_net.h"
#include "learning/ppo.h"
#include "learning/state_dict.h"
#include "tests/driver/stage_inputs.hpp"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

TEST(RlAction, CrossesTheCentrelineMonotoneInAposAndRespectsTheMoveTimeFloor) {
  const ActionBounds b;  // posMax 1, a_vel in [0.2, 0.4], T >= 1
  // |y'| = (a_pos + 1) / 2 on the side opposite y: -1 the centreline, +1 one diameter out.
  AgentMove m = agentMove({0.6, 0.4}, 0.5, b);
  EXPECT_DOUBLE_EQ(m.yTarget, -0.8);
  EXPECT_DOUBLE_EQ(m.duration, 1.3 / 0.4);
  EXPECT_DOUBLE_EQ(agentMove({-0.6, 0.4}, 0.5, b).yTarget, -0.2);
  EXPECT_DOUBLE_EQ(agentMove({-0.4, 0.2}, -0.1, b).yTarget, 0.3);
  // The sign of a_pos is never thrown away: a larger a_pos goes further out, on either side.
  for (double y : {-0.7, 0.0, 0.4}) {
    double previous = -1;
    for (double x = -1; x <= 1.0001; x += 0.25) {
      const double distance = std::abs(agentMove({x, 0.3}, y, b).yTarget);
      EXPECT_GT(distance, previous) << "a_pos " << x << " from y " << y;
      previous = distance;
    }
  }
  // a_pos = -1 holds the centreline (for minMoveTime); from y = 0 the target is on the +y side.
  m = agentMove({-1, 0.3}, 0.0, b);
  EXPECT_DOUBLE_EQ(m.yTarget, 0.0);
  EXPECT_DOUBLE_EQ(m.duration, 1.0);
  EXPECT_DOUBLE_EQ(agentMove({0.0, 0.3}, 0.0, b).yTarget, 0.5);
  // posMax scales the distance; out-of-range a_pos is held to [-1, 1].
  ActionBounds half = b;
  half.posMax = 0.5;
  EXPECT_DOUBLE_EQ(agentMove({1.0, 0.3}, 0.2, half).yTarget, -0.5);
  EXPECT_DOUBLE_EQ(agentMove({1.7, 0.4}, -0.2, b).yTarget, 1.0);
  EXPECT_DOUBLE_EQ(agentMove({1.7, 0.4}, -0.2, b).duration, 1.2 / 0.4);

  // Policy units [-1, 1]^2 -> physical action.
  PhysicalAction a = physicalAction(-1, -1, b);
  EXPECT_DOUBLE_EQ(a.aPos, -1.0);
  EXPECT_DOUBLE_EQ(a.aVel, 0.2);
  a = physicalAction(0.5, 1, b);
  EXPECT_DOUBLE_EQ(a.aPos, 0.5);
  EXPECT_DOUBLE_EQ(a.aVel, 0.4);
  EXPECT_DOUBLE_EQ(physicalAction(0, 0, b).aVel, 0.3);
  EXPECT_DOUBLE_EQ(physicalAction(3, -4, b).aPos, 1.0);
}

TEST(RlConfig, BadFieldsAreNamedWithTheirRange) {
  auto message = [](const json& j) {
    try {
      parseRlConfig(j, "rl.json");
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message({{"episodes", 0}}).find("rl.json: field 'episodes' = 0 is out of range"),
            std::string::npos)
      << message({{"episodes", 0}});
  EXPECT_NE(message({{"velMin", 0.5}, {"velMax", 0.4}}).find("'velMin' = 0.5 must not exceed"),
            std::string::npos);
  EXPECT_NE(message({{"window", 200}, {"developTime", 5}}).find("needs developTime >= 20"),
            std::string::npos);
  EXPECT_NE(message({{"stdSchedule", "cubic"}}).find("stdSchedule"), std::string::npos);
  EXPECT_NE(message({{"episdes", 3}}).find("unknown field 'episdes'"), std::string::npos);
}

TEST(SyntheticEnvironment, SamplesFollowTheMoveAndStatesRestore) {
  TempFolder dir;
  SyntheticEnvironment env(dir.path());
  env.reset();
  const std::vector<Sample> a = env.step({0.6, 2.0});
  ASSERT_EQ(a.size(), 20u);
  EXPECT_NEAR(a.back().time, 2.0, 1e-12);
  EXPECT_DOUBLE_EQ(a.back().agentY, 0.6);
  EXPECT_NEAR(a[9].agentY, 0.3, 1e-12);  // halfway along the half-cosine
  const std::vector<Sample> b = env.step({-0.6, 4.0});
  // Another object returns to t = 2 and repeats the move exactly.
  SyntheticEnvironment again(dir.path());
  again.restoreState(2.0);
  EXPECT_DOUBLE_EQ(again.agentY(), 0.6);
  const std::vector<Sample> c = again.step({-0.6, 4.0});
  ASSERT_EQ(c.size(), b.size());
  for (size_t k = 0; k < b.size(); ++k) EXPECT_EQ(c[k].p, b[k].p);
  // The landscape written out here, not taken from the class: the move from 0.6 to -0.6 over 4
  // units (speed 0.3) starts at t = 2, wake phase 2.6, where the best distance is
  // 0.65 + 0.25 cos(2.6).
  const double best = 0.65 + 0.25 * std::cos(2.6);
  const double expected = 0.35 + 0.5 * (0.6 - best) * (0.6 - best) + 0.5 * 0.05 * 0.05;
  EXPECT_NEAR(b.front().agentCd, expected + 0.02 * std::sin(2 * b.front().time), 1e-12);
  EXPECT_NEAR(b.back().agentCd, expected + 0.02 * std::sin(2 * b.back().time), 1e-12);
}

std::string writeConfig(const std::string& dir, const json& j) {
  const std::string path = dir + "/rl.json";
  std::ofstream(path) << j.dump();
  return path;
}

std::vector<double> meanCdOf(const std::string& logFile) {
  std::vector<double> out;
  for (const json& line : readJsonLines(logFile)) out.push_back(line.at("mean_cd").get<double>());
  return out;
}

// The synthetic wake, written out from its definition (synthetic_environment.hpp): a move to
// distance d at speed v starting at wake phase phi costs 0.35 + 0.5 (d - 0.65 - 0.25 cos phi)^2
// + 0.5 (v - 0.35)^2. Over uniformly spread phases the best state-blind policy (d = 0.65,
// v = 0.35) averages 0.35 + 0.5 x 0.25^2 / 2 = 0.365625; the state-aware optimum is 0.35.
constexpr double kStateAwareOptimum = 0.35;
constexpr double kStateBlindOptimum = 0.35 + 0.5 * 0.25 * 0.25 / 2;

double meanOver(const std::vector<double>& v, size_t first, size_t count) {
  double s = 0;
  for (size_t k = first; k < first + count; ++k) s += v[k];
  return s / double(count);
}

// PPO at the paper's budget and rates (100 episodes x 10 actions, policy lr 1e-4, value lr 1e-3,
// gamma 0.99, lambda 0.95, clip 0.2; a 1-unit window for speed), 5 seeds, against a control
// whose policy never updates (policyLr 0: the same draws and value fits, so a falling curve can
// only come from the std schedule). Endpoint: the mean Cd of episodes 81-100.
TEST(RlSynthetic, PpoBeatsTheBestStateBlindPolicyAndTheNoUpdateControl) {
  TempFolder dir;
  const json paper = {{"episodes", 100}, {"actionsPerEpisode", 10}, {"stdEpisodes", 100},
                      {"window", 10},    {"developTime", 2},        {"policyLr", 1e-4},
                      {"valueLr", 1e-3}, {"minibatch", 10}};
  json control = paper;
  control["policyLr"] = 0.0;
  std::ostringstream progress;
  RlOptions learner = syntheticRlOptions(dir.path() + "/ppo", writeConfig(dir.path(), paper));
  learner.repeats = 5;
  learner.progress = &progress;
  const RlResult learned = runRl(learner);
  fs::create_directories(dir.path() + "/control");
  RlOptions still = syntheticRlOptions(dir.path() + "/control/out",
                                       writeConfig(dir.path() + "/control", control));
  still.repeats = 5;
  still.progress = &progress;
  const RlResult unchanged = runRl(still);
  ASSERT_EQ(learned.runs.size(), 5u);
  ASSERT_EQ(unchanged.runs.size(), 5u);

  int beatBlind = 0, beatControl = 0;
  std::ostringstream table;
  for (size_t k = 0; k < 5; ++k) {
    ASSERT_EQ(learned.runs[k].meanCd.size(), 100u);
    const double endpoint = meanOver(learned.runs[k].meanCd, 80, 20);
    const double reference = meanOver(unchanged.runs[k].meanCd, 80, 20);
    table << "seed " << k << ": PPO " << endpoint << ", no-update control " << reference << "\n";
    beatBlind += endpoint < kStateBlindOptimum;
    beatControl += endpoint < reference - 0.005;
    // The control cannot get below the state-blind optimum: it has no way to read the wake.
    EXPECT_GT(reference, kStateBlindOptimum) << table.str();
  }
  EXPECT_GE(beatBlind, 4) << table.str() << progress.str();
  EXPECT_GE(beatControl, 4) << table.str();

  // The learned actions follow the wake: over episodes 81-100 the distance chosen correlates
  // with the phase's best distance, 0.65 + 0.25 cos(1.3 t_start), by more than 0.5 in the median
  // seed (one seed alone varies: 0.52-0.93 with the campaigns' settings, 0.44-0.96 with the KL
  // guard at 0.01, data/rl/synthetic-trust-region/summary.json's runs).
  std::vector<double> correlations;
  std::vector<double> chosen, best;
  for (int seed = 4; seed >= 0; --seed) {
    const std::vector<json> log =
        readJsonLines(dir.path() + "/ppo/baseline-seed" + std::to_string(seed) + "/log.jsonl");
    chosen.clear(), best.clear();
    for (size_t e = 80; e < log.size(); ++e)
      for (const json& a : log[e].at("actions")) {
        chosen.push_back(std::abs(a.at("y_target").get<double>()));
        best.push_back(0.65 + 0.25 * std::cos(1.3 * a.at("t_start").get<double>()));
      }
    correlations.push_back(learning::correlation(chosen, best));
    table << "seed " << seed << ": correlation with the wake " << correlations.back() << "\n";
  }
  std::sort(correlations.begin(), correlations.end());
  EXPECT_GT(correlations[2], 0.5) << table.str();
  const std::vector<json> log = readJsonLines(dir.path() + "/ppo/baseline-seed0/log.jsonl");
  // And the position mean left zero (distance 0.5), where the old sign-folding mapping had no
  // gradient, towards the landscape's 0.65 on average.
  double meanDistance = 0;
  for (double d : chosen) meanDistance += d / double(chosen.size());
  EXPECT_GT(meanDistance, 0.6) << table.str();
  // Every update logs the diagnostics of its learning signal.
  for (const char* key : {"approx_kl", "clip_fraction", "explained_variance",
                          "advantage_step_correlation", "epochs", "reward_baseline"})
    EXPECT_TRUE(log.back().contains(key)) << key;
}

// tools/rl_table.py reads the same numbers from the logs that the driver writes: the last fifth
// of a run's episodes and the random reference over all its episodes.
TEST(RlSynthetic, RlTableReadsTheDriversLogs) {
  TempFolder dir;
  const std::string config = writeConfig(
      dir.path(), {{"episodes", 10}, {"stdEpisodes", 10}, {"window", 10}, {"developTime", 2}});
  RlOptions o = syntheticRlOptions(dir.path() + "/out", config);
  o.encoders = {"baseline", "random"};
  std::ostringstream progress;
  o.progress = &progress;
  const RlResult result = runRl(o);
  ASSERT_EQ(result.runs.size(), 2u);
  const std::vector<double>& learned = result.runs[0].meanCd;
  const std::vector<double>& random = result.runs[1].meanCd;
  EXPECT_TRUE(result.summary.at("encoders").contains("baseline"));
  EXPECT_TRUE(result.summary.at("encoders").contains("random"));
  const std::string tableJson = dir.file("table.json");
  const std::optional<std::string> table = captureOutput(
      {PERCEPTFOAM_TEST_PYTHON, std::string(PERCEPTFOAM_SOURCE_DIR) + "/tools/rl_table.py",
       dir.path() + "/out", "--json", tableJson},
      60);
  ASSERT_TRUE(table.has_value()) << "tools/rl_table.py failed";
  EXPECT_NE(table->find("| baseline-seed0 | 10 |"), std::string::npos) << *table;
  const json t = readJsonFile(tableJson);
  EXPECT_EQ(t.at("tail"), 2);
  EXPECT_NEAR(t.at("encoders").at("baseline").at("last").at("mean").get<double>(),
              meanOver(learned, 8, 2), 1e-12);
  EXPECT_NEAR(t.at("encoders").at("random").at("all").at("mean").get<double>(),
              meanOver(random, 0, 10), 1e-12);
  int moves = 0;
  for (const json& bin : t.at("moves_by_abs_y_target")) moves += bin.at("moves").get<int>();
  EXPECT_EQ(moves, 2 * 10 * 5);  // two runs, 10 episodes of the reduced preset's 5 actions
}

// A run stopped after episode 2 (as if killed) and resumed has the same learning curve, losses
// and final weights as an uninterrupted one; both with two environments merged per update.
// The KL guard keeps every update inside its trust region: at a learning rate 30x the paper's,
// which without the guard takes updates far past it, no update's KL over the whole rollout
// (logged after the update) exceeds 1.5 targetKl, and the guard is seen to act.
TEST(RlSynthetic, KlGuardKeepsEveryUpdateWithinOneAndAHalfTargetKl) {
  TempFolder dir;
  const auto run = [&](double targetKl, const std::string& name) {
    const std::string config = dir.path() + "/" + name + ".json";
    std::ofstream(config) << json{{"episodes", 8},    {"actionsPerEpisode", 10},
                                  {"window", 10},     {"developTime", 2},
                                  {"policyLr", 3e-3}, {"minibatch", 10},
                                  {"ppoEpochs", 10},  {"stdStart", 0.1},
                                  {"stdEnd", 0.05},   {"targetKl", targetKl},
                                  {"stdEpisodes", 8}}
                                 .dump();
    RlOptions o = syntheticRlOptions(dir.path() + "/" + name, config);
    runRl(o);
    return readJsonLines(dir.path() + "/" + name + "/baseline-seed0/log.jsonl");
  };
  const double target = 0.01;
  const std::vector<json> guarded = run(target, "guarded");
  const std::vector<json> free = run(0, "free");
  ASSERT_EQ(guarded.size(), 8u);
  int stopped = 0;
  double freeLargest = 0;
  for (const json& line : guarded) {
    EXPECT_LE(line.at("approx_kl").get<double>(), 1.5 * target + 1e-12)
        << "episode " << line.at("episode");
    // The last epoch's KL is the update's.
    EXPECT_DOUBLE_EQ(line.at("approx_kl_epochs").back().get<double>(),
                     line.at("approx_kl").get<double>());
    stopped += line.at("kl_stopped").get<bool>();
  }
  for (const json& line : free) {
    freeLargest = std::max(freeLargest, line.at("approx_kl").get<double>());
    EXPECT_FALSE(line.at("kl_stopped").get<bool>());
    EXPECT_EQ(line.at("policy_steps").get<int>(), 10);
  }
  EXPECT_GT(stopped, 0) << "the guard never acted: the test no longer tests it";
  EXPECT_GT(freeLargest, 1.5 * target) << "without the guard the updates must leave the region";
}

// `driver rl evaluate`: a trained policy by its mean action, from OUT's developed flow or from
// where its run ended; deterministic (two evaluations log the same), no noise, no update.
TEST(RlSynthetic, EvaluationActsByThePolicysMeanAndStartsWhereAsked) {
  TempFolder dir;
  const std::string config =
      writeConfig(dir.path(), {{"episodes", 3}, {"window", 10}, {"developTime", 2}});
  RlOptions train = syntheticRlOptions(dir.path() + "/train", config);
  runRl(train);
  const std::string run = dir.path() + "/train/baseline-seed0";
  const std::string policy = run + "/policy.json";

  RlOptions evaluate = syntheticRlOptions(dir.path() + "/eval", config);
  evaluate.encoders = {"evaluate"};
  evaluate.weights = policy;
  evaluate.episodes = 2;
  runRl(evaluate);
  runRl([&] {
    RlOptions again = evaluate;
    again.runName = "again";
    return again;
  }());
  const std::vector<json> log =
      readJsonLines(dir.path() + "/eval/evaluate-baseline-seed0/log.jsonl");
  const std::vector<json> again = readJsonLines(dir.path() + "/eval/again/log.jsonl");
  ASSERT_EQ(log.size(), 2u);
  ASSERT_EQ(again.size(), 2u);
  for (size_t k = 0; k < log.size(); ++k) {
    EXPECT_EQ(log[k].at("actions"), again[k].at("actions"));
    EXPECT_DOUBLE_EQ(log[k].at("std").get<double>(), 0.0);
    EXPECT_FALSE(log[k].contains("approx_kl"));  // no update
  }
  // The first action is the policy's mean on the developed flow's window, computed here.
  const json developed = readJsonFile(dir.path() + "/eval/developed/developed.json");
  const auto frames = developed.at("frames").get<std::vector<std::vector<float>>>();
  learning::Mat<float> window(Eigen::Index(frames.front().size()), Eigen::Index(frames.size()));
  for (size_t t = 0; t < frames.size(); ++t)
    for (size_t i = 0; i < frames[t].size(); ++i)
      window(Eigen::Index(i), Eigen::Index(t)) = frames[t][i];
  const learning::PerceptionNet<float> net = learning::load_perception_net<float>(policy);
  const learning::Mat<float> mean =
      net.head_infer("policy", net.hidden_infer(learning::stack_windows<float>({window})))
          .array()
          .tanh();
  const ActionBounds bounds = rlPreset("reduced").bounds;
  const PhysicalAction expected = physicalAction(mean(0, 0), mean(1, 0), bounds);
  const json& first = log.front().at("actions").front();
  EXPECT_NEAR(first.at("a_pos").get<double>(), expected.aPos, 1e-6);
  EXPECT_NEAR(first.at("a_vel").get<double>(), expected.aVel, 1e-6);
  EXPECT_DOUBLE_EQ(log.front().at("t_start").get<double>(), 2.0);

  // From where the run ended: its last episode's end.
  RlOptions fromRun = evaluate;
  fromRun.fromRun = run;
  fromRun.runName = "from-run";
  runRl(fromRun);
  const std::vector<json> trained = readJsonLines(run + "/log.jsonl");
  const std::vector<json> continued = readJsonLines(dir.path() + "/eval/from-run/log.jsonl");
  EXPECT_DOUBLE_EQ(continued.front().at("t_start").get<double>(),
                   trained.back().at("t_end").get<double>());

  // A file without a policy head is refused naming it.
  RlOptions wrong = evaluate;
  wrong.weights = dir.path() + "/encoder.json";
  learning::PerceptionNet<float> encoder(learning::PerceptionConfig{}, 1);
  learning::save_weights(wrong.weights, encoder);
  wrong.runName = "wrong";
  EXPECT_NE(errorOf([&] { runRl(wrong); }).find("encoder.json has no 'policy' head"),
            std::string::npos);
}

TEST(RlSynthetic, ResumedRunEqualsUninterruptedRun) {
  TempFolder dir;
  const std::string config = writeConfig(
      dir.path(), {{"episodes", 6}, {"window", 10}, {"developTime", 2}, {"policyLr", 1e-3}});
  std::ostringstream progress;
  RlOptions whole = syntheticRlOptions(dir.path() + "/whole", config);
  whole.envs = 2;
  whole.progress = &progress;
  runRl(whole);

  RlOptions part = syntheticRlOptions(dir.path() + "/part", config);
  part.envs = 2;
  part.progress = &progress;
  part.stopAfterEpisode = 2;
  runRl(part);
  EXPECT_EQ(meanCdOf(dir.path() + "/part/baseline-seed0/log.jsonl").size(), 2u);
  // Without --resume the existing run is not overwritten.
  EXPECT_THROW(runRl(part), TrainingError);
  part.stopAfterEpisode = 0;
  part.resume = true;
  runRl(part);

  const std::vector<json> a = readJsonLines(dir.path() + "/whole/baseline-seed0/log.jsonl");
  const std::vector<json> b = readJsonLines(dir.path() + "/part/baseline-seed0/log.jsonl");
  ASSERT_EQ(a.size(), 6u);
  ASSERT_EQ(b.size(), 6u);
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].at("mean_cd"), b[k].at("mean_cd")) << "episode " << k + 1;
    EXPECT_EQ(a[k].at("actions"), b[k].at("actions")) << "episode " << k + 1;
    EXPECT_EQ(a[k].at("policy_loss"), b[k].at("policy_loss")) << "episode " << k + 1;
  }
  const json wa = readJsonFile(dir.path() + "/whole/baseline-seed0/policy.json");
  const json wb = readJsonFile(dir.path() + "/part/baseline-seed0/policy.json");
  EXPECT_EQ(wa, wb);

  // A corrupted checkpoint falls back to the previous one, saying so, and still ends equal.
  { std::ofstream(dir.path() + "/part/baseline-seed0/checkpoint.json") << "{ truncated"; }
  progress.str("");
  runRl(part);
  EXPECT_NE(progress.str().find("using the previous checkpoint"), std::string::npos)
      << progress.str();
  EXPECT_EQ(readJsonLines(dir.path() + "/part/baseline-seed0/log.jsonl").size(), 6u);
}

}  // namespace
}  // namespace perceptfoam
