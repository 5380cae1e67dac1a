// `driver rl` without a solver: the action mapping of SPEC section 6, config errors, PPO learning
// on the synthetic drag landscape, and checkpoint + resume giving the uninterrupted learning curve.
#include "driver/rl.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "driver/config.hpp"
#include "driver/manifest.hpp"
#include "driver/process.hpp"
#include "driver/synthetic_environment.hpp"
#include "driver/training_common.hpp"
#include "tests/driver/stage_inputs.hpp"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

TEST(RlAction, CrossesTheCentrelineAndRespectsBoundsAndTheMoveTimeFloor) {
  const ActionBounds b;  // |a_pos| <= 1, a_vel in [0.2, 0.4], T >= 1
  // From above the centreline to below it, whatever a_pos's sign.
  AgentMove m = agentMove({0.8, 0.4}, 0.5, b);
  EXPECT_DOUBLE_EQ(m.yTarget, -0.8);
  EXPECT_DOUBLE_EQ(m.duration, 1.3 / 0.4);
  m = agentMove({-0.8, 0.4}, 0.5, b);
  EXPECT_DOUBLE_EQ(m.yTarget, -0.8);
  // From below to above.
  EXPECT_DOUBLE_EQ(agentMove({-0.3, 0.2}, -0.1, b).yTarget, 0.3);
  // On the centreline a_pos keeps its sign.
  EXPECT_DOUBLE_EQ(agentMove({-0.3, 0.2}, 0.0, b).yTarget, -0.3);
  EXPECT_DOUBLE_EQ(agentMove({0.3, 0.2}, 0.0, b).yTarget, 0.3);
  // A short move still takes minMoveTime.
  EXPECT_DOUBLE_EQ(agentMove({0.05, 0.4}, 0.05, b).duration, 1.0);
  // Out-of-range inputs are held to the bounds.
  m = agentMove({1.7, 0.9}, -0.2, b);
  EXPECT_DOUBLE_EQ(m.yTarget, 1.0);
  EXPECT_DOUBLE_EQ(m.duration, 1.2 / 0.4);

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
  EXPECT_NEAR(b.front().agentCd,
              SyntheticEnvironment::expectedDrag(-0.6, 0.3) + 0.02 * std::sin(2 * b.front().time),
              1e-12);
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

// The landscape's best policy crosses to |y| = 0.6 at speed 0.3 (Cd 0.35); uniformly random
// actions average about 0.39. PPO must get most of the way within 60 episodes (300 actions).
TEST(RlSynthetic, PpoLowersTheDragTowardsTheKnownOptimum) {
  TempFolder dir;
  const std::string config = writeConfig(dir.path(), {{"policyLr", 1e-3},
                                                      {"valueLr", 3e-3},
                                                      {"episodes", 60},
                                                      {"stdEpisodes", 60},
                                                      {"stdEnd", 0.1},
                                                      {"window", 10},
                                                      {"developTime", 2}});
  RlOptions o = syntheticRlOptions(dir.path() + "/out", config);
  o.encoders = {"baseline", "random"};
  std::ostringstream progress;
  o.progress = &progress;
  const RlResult result = runRl(o);
  ASSERT_EQ(result.runs.size(), 2u);
  const std::vector<double>& learned = result.runs[0].meanCd;
  const std::vector<double>& random = result.runs[1].meanCd;
  ASSERT_EQ(learned.size(), 60u);
  auto mean = [](const std::vector<double>& v, size_t first, size_t count) {
    double s = 0;
    for (size_t k = first; k < first + count; ++k) s += v[k];
    return s / double(count);
  };
  const double first = mean(learned, 0, 10), last = mean(learned, 50, 10);
  const double reference = mean(random, 0, 60);
  EXPECT_LT(last, first - 0.015) << progress.str();
  EXPECT_LT(last, reference - 0.01) << "random " << reference << " learned " << last;
  EXPECT_LT(last, 0.38);
  // The summary has both encoders.
  EXPECT_TRUE(result.summary.at("encoders").contains("baseline"));
  EXPECT_TRUE(result.summary.at("encoders").contains("random"));

  // tools/rl_table.py reads the same numbers from the logs: the last fifth (12 episodes) and the
  // random reference over all its episodes.
  const std::string tableJson = dir.file("table.json");
  const std::optional<std::string> table = captureOutput(
      {PERCEPTFOAM_TEST_PYTHON, std::string(PERCEPTFOAM_SOURCE_DIR) + "/tools/rl_table.py",
       dir.path() + "/out", "--json", tableJson},
      60);
  ASSERT_TRUE(table.has_value()) << "tools/rl_table.py failed";
  EXPECT_NE(table->find("| baseline-seed0 | 60 |"), std::string::npos) << *table;
  const json t = readJsonFile(tableJson);
  EXPECT_EQ(t.at("tail"), 12);
  EXPECT_NEAR(t.at("encoders").at("baseline").at("last").at("mean").get<double>(),
              mean(learned, 48, 12), 1e-12);
  EXPECT_NEAR(t.at("encoders").at("random").at("all").at("mean").get<double>(), reference, 1e-12);
  int moves = 0;
  for (const json& bin : t.at("moves_by_abs_y_target")) moves += bin.at("moves").get<int>();
  EXPECT_EQ(moves, 2 * 60 * 5);  // two runs, 60 episodes of 5 actions
}

// A run stopped after episode 2 (as if killed) and resumed has the same learning curve, losses
// and final weights as an uninterrupted one; both with two environments merged per update.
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
