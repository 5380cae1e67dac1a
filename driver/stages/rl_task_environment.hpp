// The task of `driver rl`, one action at a time, for learners that live outside the driver: the
// Python module (python/perceptfoam, Gymnasium's API) wraps this class. It is the same task as
// `driver rl` plays: the developed flow of OUT/developed (made once, shared with `driver rl` runs
// of the same OUT), the same action mapping and reward (takeAction), the same window of pressures
// as the state. Only the learner is someone else's.
//
//   reset()            first call: the developed flow (made if OUT has none; forked into
//                      OUT/<name>/); later calls start a new episode where the flow is (the
//                      episodes of a continuing simulation, as `driver rl`), or, with
//                      restore, back at the developed state (every episode from the same flow)
//   step(x0, x1)       one action in policy units ([-1, 1]^2, clipped): the new window, the reward
//                      and its parts, the move's mean Cd and Cl, the agent's y and the time;
//                      `truncated` after actionsPerEpisode actions (then reset() again)
#pragma once

#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/core/run_lock.hpp"
#include "driver/stages/rl.hpp"
#include "driver/stages/rl_run.hpp"

namespace perceptfoam {

struct RlTaskEnvironmentConfig {
  std::string environment = "synthetic";   // openfoam (the real solver) | synthetic (a model wake)
  std::filesystem::path out;               // the output folder: developed/ and <name>/ inside
  std::string name = "env0";               // the environment's own folder OUT/<name>
  RlConfig task = rlPreset("paperSmall");  // mesh, Re, window, actionsPerEpisode, developTime,
                                           // bounds, reward (the learner's fields are unused)
  double stallTimeout = 600;  // wall seconds without a new sample before a solver counts as hung
};

// From a JSON object: the keys environment, out, name, preset (rlPreset: the base of the task,
// default paperSmall) and stallTimeout; every other key is a field of `driver rl`'s config
// (docs/config.md). Errors (ConfigError) name `source`, the field and its allowed values.
RlTaskEnvironmentConfig parseRlTaskEnvironmentConfig(const nlohmann::json& j,
                                                     const std::string& source);

struct RlTaskStep {
  std::vector<std::vector<float>> window;  // the state after the move: `window` frames of taps
  double reward = 0;
  RewardParts parts;
  bool truncated = false;  // the episode's last action
  double cd = 0, cl = 0;   // the agent's mean Cd and Cl over the move
  double y = 0, yTarget = 0, time = 0, duration = 0;
  int samples = 0;
};

class RlTaskEnvironment {
 public:
  // Takes OUT/<name>'s lock (RunLockBusy when another process uses it); makes nothing yet.
  explicit RlTaskEnvironment(RlTaskEnvironmentConfig config);
  ~RlTaskEnvironment();

  // Starts an episode and returns its first state (see the header comment). `progress` receives
  // the developed flow's progress lines when it has to be made.
  std::vector<std::vector<float>> reset(bool restoreDeveloped, std::ostream& progress);
  // One action (x0: the position, x1: the speed, policy units). Throws std::logic_error before
  // reset() or after the episode's last action, SolverError when the solver fails.
  RlTaskStep step(double x0, double x1);
  // Stops the flow and releases OUT/<name>'s lock (another environment may take the name); reset()
  // and step() then throw std::logic_error. Closing again does nothing.
  void close();
  bool closed() const { return closed_; }

  double time() const { return env_ ? env_->time() : 0.0; }
  double agentY() const { return env_ ? env_->agentY() : 0.0; }
  int actionsTaken() const { return actions_; }
  // Pressure taps per frame: those of the cases `driver gen-case` writes (and the synthetic
  // environment's), known before the first reset.
  static int taps();
  const RlTaskEnvironmentConfig& config() const { return config_; }
  std::filesystem::path folder() const { return config_.out / config_.name; }

 private:
  RlTaskEnvironmentConfig config_;
  RunLock lock_;
  Developed developed_;
  std::unique_ptr<FluidEnvironment> env_;
  FrameWindow frames_;
  int actions_ = -1;  // actions of this episode; -1 before the first reset
  bool closed_ = false;
};

}  // namespace perceptfoam
