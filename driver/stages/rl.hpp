// `driver rl`: drag reduction by PPO (docs/paper.md section 6) on the fluid environment.
//
// The agent moves through the Karman street behind a fixed obstacle. One action = (a_pos, a_vel):
// the next position, across the centreline at |y'| = posMax (a_pos + 1) / 2, reached at mean
// speed a_vel along a half-cosine, taking at least minMoveTime; the reward is minus the agent's
// mean Cd over the move (config `reward`: or drag plus the power spent, station keeping, lift
// fluctuation; rl_reward.hpp). An episode is `actionsPerEpisode` actions of one continuing
// simulation started from developed flow (a state made once per output folder and reused by every
// run); each episode ends with a saved solver state and a checkpoint, so a run killed anywhere
// resumes
// (--resume) with the same learning curve as an uninterrupted one.
//
// Encoders: "pretrained" (perception layers of both networks from a `driver pretrain` file),
// "baseline" (random initialisation, same seed policy), and the references (rl_reference.hpp):
// "random" (uniformly random actions), "stationary" (held on the centreline), "static",
// "periodic", "phaseLocked", "follower" and "perceptionFollower", which choose their moves
// themselves: what the task offers a policy that ignores the flow and one that knows it.
// OUT/<encoder>-seed<S>/ receives
//   log.jsonl         one line per episode (actions, rewards, mean Cd, losses, KL, clip fraction,
//                     std, wall and learner seconds)
//   trajectory.jsonl  per episode: time, agent y, Cd and Cl and the obstacle's y of every sample
//   checkpoint.json   (+ checkpoint.prev.json) networks, optimisers, generators, env states
//   policy.json, value.json  final networks (PyTorch-compatible state dicts)
//   snapshots/episode<k>[-env<i>]/  the flow at the end of episode k (a standalone case: system,
//                     constant, the time folder) and taps.json, the last window of tap pressures
//   manifest.json     config, seed, versions, git revision
//   env<i>/           the case folder of environment i
// and OUT/ itself summary.json and rl.png (learning curves), trajectories.png (tools/plot_rl.py).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/core/config_schema.hpp"
#include "driver/core/environment.hpp"
#include "driver/core/executor.hpp"
#include "driver/stages/rl_reference.hpp"
#include "driver/stages/rl_reward.hpp"
#include "learning/ppo.h"

namespace perceptfoam {

// ---- The action mapping (docs/paper.md section 6 choices) ----
struct ActionBounds {
  double posMax = 1.0;  // |a_pos| <= posMax
  double velMin = 0.2, velMax = 0.4;
  double minMoveTime = 1.0;
};
struct PhysicalAction {
  double aPos = 0, aVel = 0;
};
// A policy output x in [-1, 1]^2 (clipped first) -> a_pos = x_0, a_vel linear in x_1 over
// [velMin, velMax].
PhysicalAction physicalAction(double x0, double x1, const ActionBounds& bounds);
// The move that executes `action` from agent position y: to |y'| = posMax (a_pos + 1) / 2 (a_pos
// = -1 the centreline, +1 posMax out; monotone, so the policy's sign is never thrown away) on
// the side opposite y (from y = 0: the +y side), at mean speed a_vel, taking at least
// minMoveTime.
AgentMove agentMove(const PhysicalAction& action, double y, const ActionBounds& bounds);

// ---- Configuration ----
struct RlConfig {
  // Defined out of line: GCC 12's -Wmaybe-uninitialized misfires on inlined temporaries of a
  // struct this large (default arguments `RlConfig base = {}`).
  RlConfig();
  std::string mesh = "small";  // mesh preset of the cases
  double Re = 100;
  int episodes = 100;
  int actionsPerEpisode = 10;
  int window = 100;  // frames of pressure in a state (100 = 10 units)
  // Simulated units before the first episode: the held agent's Cd still drifts after 60 (0.638
  // over t 40-60, 0.593 over t 140-160, data/reduced/test4.h5), hence 150.
  double developTime = 150;
  ActionBounds bounds;
  double stdStart = 0.5, stdEnd = 0.05;  // action std in policy units ([-1, 1] per dimension)
  int stdEpisodes = 100;                 // episodes over which the std falls
  std::string stdSchedule = "exponential";
  // PPO's hyper-parameters, documented once in learning/ppo.h; their config fields keep the
  // names of the paper's table (gamma, gaeLambda, clip, ppoEpochs, minibatch, policyLr, ...).
  // Here the KL guard is on (targetKl 0.01; the library's default is off): chosen on the
  // synthetic wake at the paper's budget (data/rl/synthetic-trust-region/summary.json), where it
  // keeps every update's KL below 0.015 at the same endpoint as the campaigns' settings (no
  // guard, cumulative baseline: 0.3548 against 0.3542 over 5 seeds), whose late updates' median
  // KL is 0.099 and the largest 0.77.
  learning::PpoHyperParameters ppo = [] {
    learning::PpoHyperParameters p;
    p.target_kl = 0.01;
    return p;
  }();
  // Rewards minus the mean reward of every action so far (this episode's included) before GAE:
  // returns of a continuing task at gamma 0.99 are ~100x a reward, far from a fresh value net,
  // and without centring the advantages rank the steps of an episode, not its actions.
  bool centreRewards = true;
  // How: "window" (minus the mean, over the std, of the last rewardWindow episodes' rewards,
  // this one's included) or "cumulative" (the campaigns before the KL guard: the mean of every
  // reward so far, which lags an improving policy).
  std::string rewardBaseline = "window";
  int rewardWindow = 10;
  // What an action is rewarded for (driver/stages/rl_reward.hpp): drag (the paper), drag plus the
  // power spent, station keeping, lift fluctuation.
  RewardConfig reward;
  // The obstacle: fixed (the paper's drag task) or a random chain as in the data sets (seed
  // obstacleSeed, written up to obstacleUntil): the task's flow, with `reward` (docs/rl.md).
  std::string obstacleMode = "fixed";
  std::uint64_t obstacleSeed = 1;
  double obstacleUntil = 20000;
  // The reference policies' settings (rl_reference.hpp); the learners ignore them.
  ReferencePolicyConfig reference;
  // > 0: a run ends after the first episode that reaches this simulated time (so that
  // references of different move lengths cover the same flow times); 0: after `episodes`.
  double stopTime = 0;
  int maxRetries = 2;  // redos of an episode whose solver failed, before giving up
  // Episodes whose final flow is kept in RUN/snapshots/ for figures (empty: the first and last).
  std::vector<int> snapshotEpisodes;
  std::uint64_t seed = 0;

  nlohmann::json toJson() const;
};

// Named configurations: paper (100 episodes of 10 actions, paperCoarse mesh), paperSmall (the
// same numbers on the small mesh: the campaign), reduced (the small mesh, fewer and shorter
// episodes, 10x / 3x the paper's rates: the landed runs of before the learning-signal fix), tiny
// (CI).
RlConfig rlPreset(const std::string& name);
// Fields of `j` override those of `base`; errors name `source`, the field and its range.
RlConfig parseRlConfig(const nlohmann::json& j, const std::string& source, RlConfig base = {});
// The field table: parsing, toJson, --help-config and docs/config.md come from it.
const ConfigSchema<RlConfig>& rlConfigSchema();

// ---- One action of the task: what `driver rl` and the Python environment both do ----
struct ActionOutcome {
  PhysicalAction action;
  AgentMove move;
  double yBefore = 0, tBefore = 0;  // agent position and time when the move started
  std::vector<Sample> samples;      // those of the move, times in (tBefore, tBefore + duration]
  RewardParts reward;
};
// Maps the policy output (x0, x1) to a move from the agent's position (physicalAction, agentMove),
// steps `env` and scores the move with c.reward. Throws SolverError when no samples come back.
ActionOutcome takeAction(FluidEnvironment& env, const RlConfig& c, double x0, double x1,
                         bool saveStateAfter);
// The same for a move chosen directly (a reference policy); `action` holds the move's equivalent
// in the action mapping's terms (a_pos = 2 |yTarget| / posMax - 1, a_vel its mean speed), for
// the logs.
ActionOutcome takeMove(FluidEnvironment& env, const RlConfig& c, AgentMove move,
                       bool saveStateAfter);

struct RlOptions {
  std::string out;
  std::string preset = "reduced";
  std::string configPath;             // JSON overriding the preset's fields
  std::vector<std::string> encoders;  // pretrained, baseline, random
  std::string weights;                // encoder file of `driver pretrain` (pretrained)
  int episodes = 0;                   // > 0 overrides the config
  std::uint64_t seed = 0;             // first seed
  bool seedGiven = false;
  int repeats = 1;  // seeds seed .. seed + repeats - 1
  // The run's folder OUT/<runName> instead of OUT/<encoder>-seed<seed> (one encoder, one
  // repeat): settings of one reference side by side over the same developed flow.
  std::string runName;
  // Deterministic evaluation (`driver rl evaluate`, encoder "evaluate"): the policy file `weights`
  // (a run's policy.json) acts by its mean action, no noise and no update, scored and logged like
  // training; fromRun: start from that run's last checkpointed state (its env0 case) instead of
  // OUT/developed.
  std::string fromRun;
  int envs = 1;  // environments side by side per run
  bool resume = false;
  std::string environment = "openfoam";  // openfoam | synthetic
  double stallTimeout = 600;
  ExecutorConfig executor;  // where the solvers run: local processes or one SLURM job each
  bool plot = true;
  int stopAfterEpisode = 0;  // testing aid: stop as if killed after this episode
  std::vector<std::string> commandLine;
  std::ostream* progress = nullptr;  // nullptr: std::cerr
};

struct RlRunResult {
  std::string encoder;
  std::uint64_t seed = 0;
  std::vector<double> meanCd;  // per episode
  double wallSeconds = 0, learnerSeconds = 0;
};

struct RlResult {
  std::vector<RlRunResult> runs;
  nlohmann::json summary;
};

RlResult runRl(const RlOptions& options);

}  // namespace perceptfoam
