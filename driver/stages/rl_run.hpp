// One run of `driver rl` (an encoder and a seed): the episode loop, its checkpoints and logs.
// Internal to the rl stage (rl.cpp makes the developed flow and the summary over runs).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/fluid/flow_factory.hpp"
#include "driver/stages/rl.hpp"
#include "learning/ppo.h"
#include "learning/rng.h"
#include "learning/tensor.h"

namespace perceptfoam {

// Pressure frames of the most recent samples, oldest first: the state of the next action.
struct FrameWindow {
  int window = 0;
  std::vector<std::vector<float>> frames;
  void push(const std::vector<double>& p) {
    frames.emplace_back(p.begin(), p.end());
    if (int(frames.size()) > window) frames.erase(frames.begin());
  }
  learning::Mat<float> matrix() const {
    if (int(frames.size()) < window)
      throw std::logic_error("rl: fewer than `window` frames before a state");
    learning::Mat<float> m(Eigen::Index(frames.front().size()), window);
    for (int t = 0; t < window; ++t)
      for (size_t i = 0; i < frames[size_t(t)].size(); ++i)
        m(Eigen::Index(i), t) = frames[size_t(t)][i];
    return m;
  }
};

// The developed-flow state every run starts from, made once in OUT/developed: the case run for
// developTime units with the agent held at y0, ending with a saved state.
struct Developed {
  std::filesystem::path dir;
  double time = 0, agentY = 0;
  FrameWindow frames;
  // The case the runs fork: DIR/case, or a run's env0 when they start from its state.
  std::filesystem::path caseDir;
  std::filesystem::path forkFrom() const { return caseDir.empty() ? dir / "case" : caseDir; }
};

// The state a run's last checkpoint holds (its first environment): its env0 case at that time,
// for runs that start where it ended (`driver rl evaluate --from RUN`). Throws ConfigError naming
// the file when RUN has no checkpoint or one of another window.
Developed developedFromRun(const std::filesystem::path& run, int window);

// What a checkpoint keeps of one environment.
struct EnvState {
  double time = 0, agentY = 0;
  learning::Rng rng;
  FrameWindow frames;
};

// The developed flow of OUT = options.out: read from OUT/developed/developed.json when it was
// made before for the same environment, mesh, Re, developTime and window (another set of them is
// a ConfigError), else made there (the case run developTime units with the agent held at y = 0,
// ending with a saved state). Waits for another process making it.
Developed prepareDeveloped(const RlConfig& config, const RlOptions& options,
                           std::ostream& progress);

// One episode's record, for log.jsonl and trajectory.jsonl.
struct EpisodeRecord {
  int episode = 0, env = 0;
  double std = 0, tStart = 0, tEnd = 0, wallSeconds = 0, learnerSeconds = 0;
  std::vector<nlohmann::json> actions;
  std::vector<double> rewards;
  double meanCd = 0;
  double meanCdPressure = 0;  // the pressure part, integrated from the taps
  std::vector<double> time, agentY, agentCd, agentCl, obstacleY;
  int retries = 0;
  double bootstrapValue = 0;  // value of the state after the last action (GAE's V_T)
  double rewardBaseline = 0;  // subtracted from the rewards before GAE (centreRewards)
  double rewardScale = 1;     // and the difference divided by it (rewardBaseline window)
};

// Chooses the policy output x in [-1, 1]^2 for the state `window` (drawing from `rng`), and
// records what the update needs (log-probability, value) in the transition.
using ActionChooser = std::function<Eigen::VectorXf(const learning::Mat<float>& window,
                                                    learning::Rng& rng, learning::Transition& t)>;

// A reference's own choice of the next move (rl_reference.hpp), instead of the action mapping.
using MoveChooser = std::function<AgentMove(const DecisionState& state)>;

// One episode from state `s`: c.actionsPerEpisode actions, each mapped to a move (agentMove), or
// chosen as a move by `chooseMove` when it is set, and stepped in `env`; the reward of an action
// is c.reward's (minus the agent's mean Cd over its samples by default). `s` ends at the
// episode's end (the last move saves the solver state); `r` and `trajectory` receive what the
// logs and the update need.
void playEpisode(FluidEnvironment& env, const RlConfig& c, const ActionChooser& choose, EnvState& s,
                 EpisodeRecord& r, std::vector<learning::Transition>& trajectory,
                 const MoveChooser& chooseMove = {});

// The log.jsonl line of an episode; `update` is the PPO update after it (null for references).
nlohmann::json episodeLogLine(const EpisodeRecord& r, const std::string& encoder,
                              std::uint64_t seed, const learning::UpdateStats* update);

// The flow every environment of a run lives in.
FlowFactory flowFactory(const RlConfig& config, const RlOptions& options);

// Runs (or, with options.resume, continues) the run OUT/<encoder>-seed<seed>/ (or OUT/<runName>/)
// from `developed`.
RlRunResult runOneRl(const RlConfig& config, const RlOptions& options, const std::string& encoder,
                     std::uint64_t seed, const Developed& developed, std::ostream& progress);

}  // namespace perceptfoam
