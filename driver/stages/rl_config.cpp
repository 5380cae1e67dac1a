// The configuration of `driver rl`: the action mapping, the field table and the presets.
#include <algorithm>
#include <cmath>
#include <limits>

#include "driver/core/config_schema.hpp"
#include "driver/stages/rl.hpp"

namespace perceptfoam {
using json = nlohmann::json;

// ---- Action mapping -----------------------------------------------------------------------------

PhysicalAction physicalAction(double x0, double x1, const ActionBounds& b) {
  x0 = std::clamp(x0, -1.0, 1.0), x1 = std::clamp(x1, -1.0, 1.0);
  return {x0, b.velMin + (b.velMax - b.velMin) * 0.5 * (x1 + 1.0)};
}

AgentMove agentMove(const PhysicalAction& a, double y, const ActionBounds& b) {
  // Cross the centreline: the target lies on the other side of y = 0 (from y = 0: +y, a fixed
  // convention, so that the distance out is the policy's whole choice).
  const double side = y > 0 ? -1.0 : 1.0;
  const double distance = b.posMax * 0.5 * (std::clamp(a.aPos, -1.0, 1.0) + 1.0);
  AgentMove move;
  move.yTarget = side * distance;
  const double speed = std::clamp(a.aVel, b.velMin, b.velMax);
  move.duration = std::max(std::abs(move.yTarget - y) / speed, b.minMoveTime);
  return move;
}

// ---- Configuration ------------------------------------------------------------------------------

const ConfigSchema<RlConfig>& rlConfigSchema() {
  static const ConfigSchema<RlConfig> schema = [] {
    ConfigSchema<RlConfig> s("config");
    s.choice(
        "mesh", {"small", "medium", "paperCoarse", "paperFine"},
        "mesh preset of the two-cylinder case", [](auto& c) -> auto& { return c.mesh; });
    s.number(
        "Re", {10, 300}, "Reynolds number", [](auto& c) -> auto& { return c.Re; });
    s.integer(
        "episodes", {1, 100000}, "episodes per run", [](auto& c) -> auto& { return c.episodes; });
    s.integer(
        "actionsPerEpisode", {1, 1000}, "actions per episode (paper 10)",
        [](auto& c) -> auto& { return c.actionsPerEpisode; });
    s.integer(
        "window", {2, 10000}, "pressure frames in a state (100 = 10 units)",
        [](auto& c) -> auto& { return c.window; });
    s.number(
        "developTime", {0.1, 1e6},
        "simulated units run once before the first episode (developed flow)",
        [](auto& c) -> auto& { return c.developTime; });
    s.number(
        "posMax", {0.01, 1},
        "largest |y'|: a move goes to |y'| = posMax (a_pos + 1) / 2 across the centreline",
        [](auto& c) -> auto& { return c.bounds.posMax; });
    s.number(
        "velMin", {0.01, 10}, "smallest a_vel (mean speed of a move)",
        [](auto& c) -> auto& { return c.bounds.velMin; });
    s.number(
        "velMax", {0.01, 10}, "largest a_vel", [](auto& c) -> auto& { return c.bounds.velMax; });
    s.number(
        "minMoveTime", {0.1, 1000}, "shortest move duration",
        [](auto& c) -> auto& { return c.bounds.minMoveTime; });
    s.number(
        "stdStart", {1e-4, 10}, "action std at episode 0 (policy units)",
        [](auto& c) -> auto& { return c.stdStart; });
    s.number(
        "stdEnd", {1e-4, 10}, "action std after stdEpisodes episodes",
        [](auto& c) -> auto& { return c.stdEnd; });
    s.integer(
        "stdEpisodes", {1, 100000}, "episodes over which the std falls",
        [](auto& c) -> auto& { return c.stdEpisodes; });
    s.choice(
        "stdSchedule", {"exponential", "linear"}, "shape of the std fall",
        [](auto& c) -> auto& { return c.stdSchedule; });
    s.number(
        "gamma", {0, 1}, "discount per action", [](auto& c) -> auto& { return c.ppo.gamma; });
    s.number(
        "gaeLambda", {0, 1}, "GAE lambda", [](auto& c) -> auto& { return c.ppo.gae_lambda; });
    s.number(
        "clip", {0.01, 1}, "PPO clipping epsilon", [](auto& c) -> auto& { return c.ppo.clip; });
    s.integer(
        "ppoEpochs", {1, 1000}, "passes over each rollout per update",
        [](auto& c) -> auto& { return c.ppo.epochs; });
    s.integer(
        "minibatch", {1, 100000},
        "transitions per gradient step (more than the rollout: the whole rollout)",
        [](auto& c) -> auto& { return c.ppo.minibatch; });
    s.number(
        "policyLr", {0, 1}, "Adam learning rate of the policy network",
        [](auto& c) -> auto& { return c.ppo.policy_lr; });
    s.number(
        "valueLr", {0, 1}, "Adam learning rate of the value network",
        [](auto& c) -> auto& { return c.ppo.value_lr; });
    s.number(
        "maxGradNorm", {0, 1e6}, "global gradient-norm clip (0 = off)",
        [](auto& c) -> auto& { return c.ppo.max_grad_norm; });
    s.number(
        "targetKl", {0, 10},
        "the KL guard: a policy step that takes the whole rollout's approx KL past 1.5 targetKl "
        "is undone and ends the policy's update (0 = off)",
        [](auto& c) -> auto& { return c.ppo.target_kl; });
    s.integer(
        "valueEpochs", {0, 1000},
        "the value net's own passes over each rollout, after the policy's (0: beside the policy "
        "on the same minibatches)",
        [](auto& c) -> auto& { return c.ppo.value_epochs; });
    s.choice(
        "reward", {"drag", "drag_power", "station_keeping", "lift_fluctuation", "harvest"},
        "what an action is rewarded for: -mean Cd (the paper); -(mean Cd + powerWeight mean "
        "|Cl vy|); -(mean Cd + stationWeight mean (|y| - stationY)^2); -(std of Cl over the "
        "move); +mean Cl vy (the power the flow does on the agent's lateral motion)",
        [](auto& c) -> auto& { return c.reward.kind; });
    s.number(
        "powerWeight", {0, 1e6}, "reward drag_power: weight of the power |Cl vy|",
        [](auto& c) -> auto& { return c.reward.powerWeight; });
    s.number(
        "stationY", {0, 10}, "reward station_keeping: the distance |y| to hold (D)",
        [](auto& c) -> auto& { return c.reward.stationY; });
    s.number(
        "stationWeight", {0, 1e6}, "reward station_keeping: weight of (|y| - stationY)^2",
        [](auto& c) -> auto& { return c.reward.stationWeight; });
    s.boolean(
        "centreRewards",
        "centre the rewards before GAE by rewardBaseline (returns near the value net's scale)",
        [](auto& c) -> auto& { return c.centreRewards; });
    s.choice(
        "rewardBaseline", {"cumulative", "window"},
        "centreRewards: minus the mean reward of every action so far (cumulative: lags an "
        "improving policy), or minus the mean and over the std of the last rewardWindow "
        "episodes' rewards (window)",
        [](auto& c) -> auto& { return c.rewardBaseline; });
    s.integer(
        "rewardWindow", {1, 100000}, "rewardBaseline window: episodes in the window",
        [](auto& c) -> auto& { return c.rewardWindow; });
    s.boolean(
        "normaliseAdvantages", "normalise advantages per update",
        [](auto& c) -> auto& { return c.ppo.normalise_advantages; });
    s.boolean(
        "trainPerception", "fine-tune the perception layers (false: frozen, only the heads learn)",
        [](auto& c) -> auto& { return c.ppo.train_perception; });
    s.choice(
        "obstacleMode", {"fixed", "random"},
        "the obstacle: fixed on the centreline (the paper's drag task) or a random chain of moves "
        "as in the data sets (targets in [-1, 1], speeds 0.2-0.4)",
        [](auto& c) -> auto& { return c.obstacleMode; });
    s.seed(
        "obstacleSeed", "seed of the obstacle's random chain (obstacleMode random)",
        [](auto& c) -> auto& { return c.obstacleSeed; });
    s.number(
        "obstacleUntil", {1, 1e6},
        "obstacleMode random: the chain is written up to this time, where the case ends",
        [](auto& c) -> auto& { return c.obstacleUntil; });
    s.number(
        "stopTime", {0, 1e6},
        "> 0: a run ends after the first episode reaching this simulated time (references of "
        "other move lengths over the same flow times); 0: after `episodes`",
        [](auto& c) -> auto& { return c.stopTime; });
    s.object("reference", "the reference policies' settings (--encoder static, periodic, ...)");
    s.number(
        "reference.holdTime", {0.1, 1000},
        "static, follower, perceptionFollower: the duration of one decision's move",
        [](auto& c) -> auto& { return c.reference.holdTime; });
    s.number(
        "reference.y", {-1, 1}, "static: the position held (D)",
        [](auto& c) -> auto& { return c.reference.y; });
    s.number(
        "reference.amplitude", {0, 1}, "periodic, phaseLocked: |y| at the end of every move (D)",
        [](auto& c) -> auto& { return c.reference.amplitude; });
    s.number(
        "reference.period", {0.2, 1000},
        "periodic, phaseLocked: the slalom's period (two moves of period / 2)",
        [](auto& c) -> auto& { return c.reference.period; });
    s.number(
        "reference.phase", {-7, 7},
        "phaseLocked: the agent's lift phase (rad; 0 = lift at its maximum) at which a move "
        "starts",
        [](auto& c) -> auto& { return c.reference.phase; });
    s.number(
        "reference.liftFrequency", {0.001, 10},
        "phaseLocked: the frequency the lift's phase is fitted at (per unit)",
        [](auto& c) -> auto& { return c.reference.liftFrequency; });
    s.number(
        "reference.phaseTolerance", {0, 100},
        "phaseLocked: a move starts now when the wait for the phase is below this (units)",
        [](auto& c) -> auto& { return c.reference.phaseTolerance; });
    s.number(
        "reference.lag", {-1000, 1000},
        "follower: L, the target is the obstacle's y L units before the move ends",
        [](auto& c) -> auto& { return c.reference.lag; });
    s.number(
        "reference.gain", {-10, 10}, "follower, perceptionFollower: k, the target is k y",
        [](auto& c) -> auto& { return c.reference.gain; });
    s.number(
        "reference.speedMax", {0.01, 10},
        "follower, perceptionFollower: the largest mean speed of a move (D per unit)",
        [](auto& c) -> auto& { return c.reference.speedMax; });
    s.text(
        "reference.weights",
        "perceptionFollower: a `driver perceive` weights file (its target the obstacle's y at "
        "the lag the follower is compared at)",
        [](auto& c) -> auto& { return c.reference.weights; });
    s.integer(
        "maxRetries", {0, 100}, "redos of an episode whose solver failed, before the run stops",
        [](auto& c) -> auto& { return c.maxRetries; });
    s.intList(
        "snapshotEpisodes", {1, 100000},
        "episodes whose final flow is kept for figures (empty: the first and the last)",
        [](auto& c) -> auto& { return c.snapshotEpisodes; });
    s.seed(
        "seed", "first seed (a run's seed sets initialisation and draws)",
        [](auto& c) -> auto& { return c.seed; });
    s.check([](const RlConfig& c, const ConfigSource& source) {
      if (c.bounds.velMin > c.bounds.velMax)
        source.fail("field 'velMin' = " + formatNumber(c.bounds.velMin) +
                    " must not exceed 'velMax' = " + formatNumber(c.bounds.velMax));
      if (c.developTime * 10 + 1e-9 < c.window)
        source.fail("field 'window' = " + std::to_string(c.window) +
                    " frames needs developTime >= " + formatNumber(c.window / 10.0) +
                    " units of developed flow before the first state (developTime = " +
                    formatNumber(c.developTime) + ")");
    });
    return s;
  }();
  return schema;
}

RlConfig::RlConfig() = default;

json RlConfig::toJson() const { return rlConfigSchema().toJson(*this); }

RlConfig rlPreset(const std::string& name) {
  RlConfig c;
  if (name == "paper") {
    c.mesh = "paperCoarse";
  } else if (name == "paperSmall") {
    // The campaign: the paper's numbers (the defaults) on the small mesh, two cores.
  } else if (name == "reduced") {
    // Two cores: ~15 simulated units per episode on the small mesh (~2 min), 30 episodes a run.
    c.episodes = 30;
    c.actionsPerEpisode = 5;
    c.stdEpisodes = 30;
    c.developTime = 60;
    c.ppo.minibatch = 5;
    // The paper's rates (the defaults). Until the learning-signal fix this preset used 10x and 3x
    // them; with centred rewards on the synthetic wake (5 seeds, last 6 of 30 episodes) the
    // paper's rates end at 0.3705 on average and the higher ones at 0.3742 (docs/rl.md).
  } else if (name == "tiny") {
    // CI: every action is a 1-unit move (|dy| <= 0.4 at >= 0.4 per unit).
    c.episodes = 2;
    c.actionsPerEpisode = 2;
    c.window = 10;
    c.developTime = 2;
    c.bounds.posMax = 0.2;
    c.bounds.velMin = 0.4;
    c.bounds.velMax = 0.5;
    c.stdEpisodes = 2;
    c.ppo.epochs = 2;
    c.ppo.minibatch = 2;
  } else {
    throw ConfigError("rl: unknown --preset '" + name +
                      "' (allowed: reduced, paper, paperSmall, tiny)");
  }
  return c;
}

RlConfig parseRlConfig(const json& j, const std::string& source, RlConfig base) {
  return rlConfigSchema().parse(j, source, std::move(base));
}

}  // namespace perceptfoam
