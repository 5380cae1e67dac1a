// One episode of `driver rl`: actions to moves to rewards, and the episode's log line.
#include <algorithm>
#include <cmath>
#include <optional>

#include "driver/core/run_files.hpp"
#include "driver/core/sample_file.hpp"
#include "driver/stages/rl_run.hpp"

namespace perceptfoam {
using json = nlohmann::json;

namespace {

ActionOutcome step(FluidEnvironment& env, const RlConfig& c, const PhysicalAction& action,
                   AgentMove move, bool saveStateAfter) {
  ActionOutcome o;
  o.action = action;
  o.move = move;
  o.move.saveStateAfter = saveStateAfter;
  o.yBefore = env.agentY(), o.tBefore = env.time();
  o.samples = env.step(o.move);
  if (o.samples.empty()) throw SolverError("rl: the solver returned no samples for a move");
  o.reward = moveReward(c.reward, o.samples, o.yBefore, o.tBefore);
  return o;
}

}  // namespace

ActionOutcome takeAction(FluidEnvironment& env, const RlConfig& c, double x0, double x1,
                         bool saveStateAfter) {
  const PhysicalAction action = physicalAction(x0, x1, c.bounds);
  return step(env, c, action, agentMove(action, env.agentY(), c.bounds), saveStateAfter);
}

ActionOutcome takeMove(FluidEnvironment& env, const RlConfig& c, AgentMove move,
                       bool saveStateAfter) {
  const PhysicalAction equivalent{2 * std::abs(move.yTarget) / c.bounds.posMax - 1,
                                  std::abs(move.yTarget - env.agentY()) / move.duration};
  return step(env, c, equivalent, move, saveStateAfter);
}

void playEpisode(FluidEnvironment& env, const RlConfig& c, const ActionChooser& choose, EnvState& s,
                 EpisodeRecord& r, std::vector<learning::Transition>& trajectory,
                 const MoveChooser& chooseMove) {
  r.tStart = env.time();
  double cdSum = 0, cdPressureSum = 0;
  long cdCount = 0;
  for (int a = 0; a < c.actionsPerEpisode; ++a) {
    Stopwatch learner;
    learning::Transition t;
    t.window = s.frames.matrix();
    const bool last = a + 1 == c.actionsPerEpisode;
    std::optional<AgentMove> chosen;
    if (chooseMove) {
      chosen = chooseMove({env.time(), env.agentY(), &t.window, 0.1});
    } else {
      t.action = choose(t.window, s.rng, t);
    }
    r.learnerSeconds += learner.seconds();

    const ActionOutcome outcome = chosen ? takeMove(env, c, *chosen, last)
                                         : takeAction(env, c, t.action(0), t.action(1), last);
    const PhysicalAction& action = outcome.action;
    const AgentMove& move = outcome.move;
    const double y0 = outcome.yBefore, t0 = outcome.tBefore;
    const std::vector<Sample>& samples = outcome.samples;
    double moveCd = 0, moveCdPressure = 0;
    for (const Sample& sample : samples) {
      s.frames.push(sample.p);
      moveCd += sample.agentCd;
      moveCdPressure += pressureCoefficientsFromTaps(sample.p).cd;
      r.time.push_back(sample.time), r.agentY.push_back(sample.agentY);
      r.agentCd.push_back(sample.agentCd), r.agentCl.push_back(sample.agentCl);
      r.obstacleY.push_back(sample.obstacleY);
    }
    cdSum += moveCd, cdPressureSum += moveCdPressure, cdCount += long(samples.size());
    const RewardParts& parts = outcome.reward;
    t.reward = parts.reward;
    r.rewards.push_back(t.reward);
    r.actions.push_back({{"a_pos", action.aPos},
                         {"a_vel", action.aVel},
                         {"y_from", y0},
                         {"y_target", move.yTarget},
                         {"t_start", t0},
                         {"t_end", env.time()},
                         {"cd_pressure", moveCdPressure / double(samples.size())},
                         {"reward_parts", parts.toJson()}});
    t.step = a;
    trajectory.push_back(std::move(t));
  }
  s.time = env.time(), s.agentY = env.agentY();
  r.tEnd = s.time;
  r.meanCd = cdSum / double(std::max(1L, cdCount));
  r.meanCdPressure = cdPressureSum / double(std::max(1L, cdCount));
}

json episodeLogLine(const EpisodeRecord& r, const std::string& encoder, std::uint64_t seed,
                    const learning::UpdateStats* update) {
  json line = {{"episode", r.episode},
               {"env", r.env},
               {"encoder", encoder},
               {"seed", seed},
               {"std", r.std},
               {"actions", r.actions},
               {"rewards", r.rewards},
               {"mean_cd", r.meanCd},
               {"mean_cd_pressure", r.meanCdPressure},
               {"t_start", r.tStart},
               {"t_end", r.tEnd},
               {"wall_s", r.wallSeconds},
               {"learner_s", r.learnerSeconds},
               {"retries", r.retries}};
  if (update) {
    line["policy_loss"] = update->policy_loss;
    line["value_loss"] = update->value_loss;
    // Of the whole rollout after the update (the campaigns before the KL guard logged the mean
    // of the minibatches' KL before each step: now approx_kl_before_steps).
    line["approx_kl"] = update->approx_kl;
    line["clip_fraction"] = update->clip_fraction;
    line["approx_kl_epochs"] = update->approx_kl_epochs;
    line["approx_kl_before_steps"] = update->approx_kl_before_steps;
    line["policy_steps"] = update->policy_steps;
    line["kl_stopped"] = update->kl_stopped;
    line["gradient_steps"] = update->gradient_steps;
    line["epochs"] = update->epochs;
    line["explained_variance"] = update->explained_variance;
    line["advantage_step_correlation"] = update->advantage_step_correlation;
    line["reward_baseline"] = r.rewardBaseline;
    line["reward_scale"] = r.rewardScale;
  }
  return line;
}

}  // namespace perceptfoam
