// A cheap stand-in for the fluid behind the same FluidEnvironment interface: PPO settings and the
// RL runner can be checked in seconds. It is not a flow model; its drag is a known landscape
//
//   Cd(sample) = 0.35 + 0.5 (|yTarget| - 0.6)^2 + 0.5 (speed - 0.3)^2 + 0.02 sin(2 t)
//
// over each move (yTarget the move's target, speed its mean speed |dy| / duration), so the best
// policy crosses the centreline to |y| = 0.6 at speed 0.3 (mean Cd 0.35 plus the wiggle; random
// actions average about 0.40). The pressures carry the agent's position and a travelling wave:
//   p_i(t) = 0.6 cos(theta_i) + 0.3 y(t) sin(theta_i) + 0.2 sin(2 theta_i - 1.3 t) + noise,
// with noise a hash of (sample index, tap), so the same time always gives the same sample.
// Moves are recorded in DIR/commands/agent.txt (the OpenFOAM case's format), which makes states
// restorable from another process, like the real environment.
#pragma once

#include <filesystem>
#include <memory>

#include "driver/command_file.hpp"
#include "driver/environment.hpp"

namespace perceptfoam {

class SyntheticEnvironment : public FluidEnvironment {
 public:
  explicit SyntheticEnvironment(std::filesystem::path dir, int taps = 200,
                                double sampleInterval = 0.1);

  std::vector<Sample> reset() override;
  std::vector<Sample> step(const AgentMove& move) override;
  void restoreState(double time) override;
  double time() const override { return time_; }
  double agentY() const override { return agentY_; }
  void close() override {}

  // The landscape's mean drag over a move to `yTarget` at mean speed `speed` (without the wiggle).
  static double expectedDrag(double yTarget, double speed);

 private:
  Sample sampleAt(long index, double y, double cd) const;
  std::filesystem::path dir_;
  int taps_;
  double interval_;
  std::unique_ptr<CommandFileWriter> commands_;
  double time_ = 0, agentY_ = 0;
};

}  // namespace perceptfoam
