// The rewards of `driver rl` (driver/stages/rl_reward.hpp): each kind on samples with known
// answers, and each on the synthetic environment, where every action's logged parts are
// recomputed from the run's own trajectory and the environment's lift formula.
#include "driver/stages/rl_reward.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "driver/core/run_files.hpp"
#include "driver/fluid/synthetic_environment.hpp"
#include "driver/stages/rl.hpp"
#include "tests/driver/stage_inputs.hpp"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

using nlohmann::json;

// Four samples 0.1 apart: y 0.1 .. 0.4 from y = 0 at t = 0 (velocity 1), Cd 1 .. 4, Cl +-1.
std::vector<Sample> fourSamples() {
  std::vector<Sample> samples;
  for (int k = 1; k <= 4; ++k) {
    Sample s;
    s.time = 0.1 * k, s.agentY = 0.1 * k, s.agentCd = k, s.agentCl = k % 2 ? 1.0 : -1.0;
    samples.push_back(s);
  }
  return samples;
}

TEST(RlReward, EachKindOnSamplesWithKnownAnswers) {
  RewardConfig c;
  c.stationY = 0.5, c.stationWeight = 10, c.powerWeight = 2;
  c.kind = "drag";
  RewardParts r = moveReward(c, fourSamples(), 0.0, 0.0);
  EXPECT_DOUBLE_EQ(r.drag, 2.5);
  EXPECT_NEAR(r.power, 1.0, 1e-12);      // |Cl| 1 at speed 1
  EXPECT_NEAR(r.station, 0.075, 1e-12);  // (0.16 + 0.09 + 0.04 + 0.01) / 4
  EXPECT_NEAR(r.liftStd, 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(r.reward, -2.5);
  c.kind = "drag_power";
  EXPECT_NEAR(moveReward(c, fourSamples(), 0.0, 0.0).reward, -4.5, 1e-12);
  c.kind = "station_keeping";
  EXPECT_NEAR(moveReward(c, fourSamples(), 0.0, 0.0).reward, -3.25, 1e-12);
  c.kind = "lift_fluctuation";
  EXPECT_NEAR(moveReward(c, fourSamples(), 0.0, 0.0).reward, -1.0, 1e-12);
  // Harvesting: Cl vy signed, +1 -1 +1 -1 at speed 1 (the alternating lift gains nothing) ...
  c.kind = "harvest";
  EXPECT_NEAR(moveReward(c, fourSamples(), 0.0, 0.0).harvest, 0.0, 1e-12);
  // ... and a lift along the motion, Cl 1 2 3 4 at speed 1 then -1 (y back down), gains
  // (1 + 2 - 3 - 4) / 4 = -1: the flow works against the agent on the way back.
  std::vector<Sample> along = fourSamples();
  for (int k = 0; k < 4; ++k) along[size_t(k)].agentCl = k + 1;
  along[2].agentY = 0.1, along[3].agentY = 0.0;
  EXPECT_NEAR(moveReward(c, along, 0.0, 0.0).reward, -1.0, 1e-12);
  // A distance, not a side: the mirror image scores the same.
  std::vector<Sample> mirrored = fourSamples();
  for (Sample& s : mirrored) s.agentY = -s.agentY;
  c.kind = "station_keeping";
  EXPECT_NEAR(moveReward(c, mirrored, 0.0, 0.0).reward, -3.25, 1e-12);
  EXPECT_THROW(moveReward(c, {}, 0.0, 0.0), std::invalid_argument);
  EXPECT_NE(errorOf([] {
              parseRlConfig({{"reward", "lift"}}, "rl.json");
            }).find("'reward'"),
            std::string::npos);
}

TEST(RlReward, EveryKindOnTheSyntheticEnvironmentLogsPartsThatAddUp) {
  for (const std::string kind :
       {"drag", "drag_power", "station_keeping", "lift_fluctuation", "harvest"}) {
    TempFolder dir;
    const std::string config = dir.file("rl.json");
    std::ofstream(config) << json{{"episodes", 2},     {"window", 10},     {"developTime", 2},
                                  {"reward", kind},    {"powerWeight", 3}, {"stationY", 0.4},
                                  {"stationWeight", 5}}
                                 .dump();
    RlOptions o = syntheticRlOptions(dir.file("out"), config);
    o.encoders = {"random"};
    std::ostringstream progress;
    o.progress = &progress;
    runRl(o);
    const auto log = readJsonLines(dir.file("out/random-seed0/log.jsonl"));
    const auto trajectory = readJsonLines(dir.file("out/random-seed0/trajectory.jsonl"));
    ASSERT_EQ(log.size(), 2u) << kind;
    int checked = 0;
    for (size_t e = 0; e < log.size(); ++e) {
      const std::vector<double> time = trajectory[e]["time"];
      const std::vector<double> y = trajectory[e]["agent_y"];
      const std::vector<double> cd = trajectory[e]["agent_cd"];
      for (size_t a = 0; a < log[e]["actions"].size(); ++a) {
        const json& action = log[e]["actions"][a];
        const json& parts = action["reward_parts"];
        const double reward = log[e]["rewards"][a];
        // The parts, recomputed from the samples of this move.
        double drag = 0, station = 0, power = 0, harvest = 0, cl = 0, cl2 = 0, n = 0;
        double yPrev = action["y_from"], tPrev = action["t_start"];
        for (size_t k = 0; k < time.size(); ++k) {
          if (time[k] <= action["t_start"].get<double>() + 1e-9 ||
              time[k] > action["t_end"].get<double>() + 1e-9)
            continue;
          const double lift = 0.8 * y[k] * std::sin(SyntheticEnvironment::wakePhase(time[k]));
          drag += cd[k], station += std::pow(std::abs(y[k]) - 0.4, 2);
          power += std::abs(lift * (y[k] - yPrev) / (time[k] - tPrev));
          harvest += lift * (y[k] - yPrev) / (time[k] - tPrev);
          // The logged lift is the sample's own.
          EXPECT_NEAR(trajectory[e]["agent_cl"][k].get<double>(), lift, 1e-12);
          cl += lift, cl2 += lift * lift, ++n;
          yPrev = y[k], tPrev = time[k];
        }
        ASSERT_GT(n, 0) << kind;
        EXPECT_NEAR(parts["drag"].get<double>(), drag / n, 1e-9) << kind;
        EXPECT_NEAR(parts["station"].get<double>(), station / n, 1e-9) << kind;
        EXPECT_NEAR(parts["power"].get<double>(), power / n, 1e-9) << kind;
        EXPECT_NEAR(parts["harvest"].get<double>(), harvest / n, 1e-9) << kind;
        EXPECT_NEAR(parts["lift_std"].get<double>(), std::sqrt(cl2 / n - (cl / n) * (cl / n)), 1e-9)
            << kind;
        const double want = kind == "drag"              ? -drag / n
                            : kind == "drag_power"      ? -(drag / n + 3 * power / n)
                            : kind == "station_keeping" ? -(drag / n + 5 * station / n)
                            : kind == "harvest"         ? harvest / n
                                                        : -std::sqrt(cl2 / n - (cl / n) * (cl / n));
        EXPECT_NEAR(reward, want, 1e-9) << kind;
        ++checked;
      }
    }
    EXPECT_EQ(checked, 2 * 5) << kind;  // the reduced preset: 5 actions an episode
  }
}

}  // namespace
}  // namespace perceptfoam
