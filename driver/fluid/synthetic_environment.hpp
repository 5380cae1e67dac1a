// A cheap stand-in for the fluid behind the same FluidEnvironment interface, with a known answer:
// PPO settings and the RL runner can be checked in seconds. It is not a flow model. A wake
// travels past the agent with phase phi(t) = 1.3 t, and the drag of a move depends on where the
// agent crosses relative to the wake's phase when the move starts:
//
//   Cd(move) = 0.35 + 0.5 (|yTarget| - d*(phi0))^2 + 0.5 (speed - 0.35)^2 + 0.02 sin(2 t),
//   d*(phi0) = 0.65 + 0.25 cos(phi0),  phi0 = phi(move start),
//
// (speed = |dy| / duration). The best state-aware policy reads phi0 from the pressures and
// crosses to d*(phi0) at speed 0.35 (mean Cd 0.35 plus the wiggle); the best state-blind one
// crosses to |y| = 0.65 always (mean 0.35 + 0.5 x 0.25^2 / 2 = 0.3656 over uniformly spread
// phases). The pressures carry the agent's position and the wake:
//   p_i(t) = 0.6 cos(theta_i) + 0.3 y(t) sin(theta_i) + 0.2 sin(2 theta_i - phi(t)) + noise,
// with noise a hash of (sample index, tap), so the same time always gives the same sample. The
// agent's lift Cl = 0.8 y sin(phi(t)) is steady only on the centreline.
// With a moving obstacle (a trajectory y_o(t) given), the wake carries its position 5 units late
// and the drag is the agent's distance to it: Cd = 0.35 + 0.5 (y(t) - y_o(t - 5))^2 + 0.02
// sin(2 t) per sample, and p_i gains 0.2 y_o(t - 5) sin(3 theta_i); the best policy follows the
// obstacle with a lag of 5 (the follower's known answer). Samples carry y_o(t) as obstacleY.
// Moves are recorded in DIR/commands/agent.txt (the OpenFOAM case's format), which makes states
// restorable from another process, like the real environment.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>

#include "driver/core/command_file.hpp"
#include "driver/core/environment.hpp"

namespace perceptfoam {

class SyntheticEnvironment : public FluidEnvironment {
 public:
  explicit SyntheticEnvironment(std::filesystem::path dir, int taps = 200,
                                double sampleInterval = 0.1,
                                std::function<double(double)> obstacle = {});

  std::vector<Sample> reset() override;
  std::vector<Sample> step(const AgentMove& move) override;
  void restoreState(double time) override;
  double time() const override { return time_; }
  double agentY() const override { return agentY_; }
  void close() override {}

  // The landscape's mean drag over a move to `yTarget` at mean speed `speed` that starts at
  // wake phase `phase` (without the wiggle).
  static double expectedDrag(double yTarget, double speed, double phase);
  // The wake's phase phi(t).
  static double wakePhase(double time) { return 1.3 * time; }
  // The lag with which a moving obstacle's position reaches the agent.
  static constexpr double kObstacleLag = 5.0;

 private:
  Sample sampleAt(long index, double y, double cd) const;
  std::filesystem::path dir_;
  int taps_;
  double interval_;
  std::function<double(double)> obstacle_;  // empty: the obstacle is fixed at y = 0
  std::unique_ptr<CommandFileWriter> commands_;
  double time_ = 0, agentY_ = 0;
};

}  // namespace perceptfoam
