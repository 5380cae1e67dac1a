// Positions along commanded moves, and the obstacle trajectories of docs/paper.md section 2.
//
// A trajectory is a list of MoveCommands (move_command.hpp): before the first command the body is
// at y0; inside a command it follows the half-cosine profile of docs/formats.md from the position
// it had at tStart; in a gap between commands and after the last one it holds the last target.
// This is exactly what the solver's commandedMotion does, so the driver can predict (and tests can
// check) where a body is at any time.
//
// The generators are deterministic functions of their inputs: random draws come from
// std::mt19937_64 seeded with ObstacleConfig::seed, turned into doubles by our own code (53 random
// bits / 2^53), because the standard library's distributions differ between implementations.
// Every command time is a multiple of `timeQuantum` (default 0.1 = the sample interval), so each
// move ends on a sample time. Durations are rounded UP to the quantum, so a move is never faster
// than the speed drawn for it.
#pragma once

#include <vector>

#include "driver/core/move_command.hpp"
#include "driver/fluid/case_config.hpp"

namespace perceptfoam {

// A validated command list with O(log n) evaluation (a 5000-unit random set has ~2000 moves and
// is evaluated at 50,000 sample times).
class HalfCosineTrajectory {
 public:
  // Throws std::invalid_argument if the commands break the ordering rules (tEnd > tStart >=
  // previous tEnd) or contain non-finite values. y ranges are not checked here.
  HalfCosineTrajectory(std::vector<MoveCommand> commands, double y0);

  double position(double t) const;
  double velocity(double t) const;  // dy/dt; 0 outside moves and at both ends of a move

  const std::vector<MoveCommand>& commands() const { return commands_; }
  double y0() const { return y0_; }

 private:
  // Index of the last command with tStart <= t, or -1.
  long commandAt(double t) const;

  std::vector<MoveCommand> commands_;
  std::vector<double> startY_;  // position at each command's tStart
  double y0_;
};

// One-off evaluations (build a HalfCosineTrajectory when evaluating many times).
double halfCosinePosition(const std::vector<MoveCommand>& commands, double y0, double t);

// The multiple of `quantum` nearest to t, computed as k / (1/quantum) when 1/quantum is an
// integer, so that 0.3 comes out as 0.3 and not 0.30000000000000004.
double quantizeTime(double t, double quantum = 0.1);

// A move from yFrom to yTarget starting at tStart with the given mean speed: duration
// max(|yTarget - yFrom| / meanSpeed, minDuration), rounded up to the quantum (at least one
// quantum). tStart must be a multiple of the quantum. This is how an action (target, speed) of
// docs/paper.md section 6 becomes a command.
MoveCommand moveAtSpeed(double tStart, double yFrom, double yTarget, double meanSpeed,
                        double minDuration, double timeQuantum = 0.1);

// The obstacle trajectory of `config.mode`, starting at tBegin (rounded up to the quantum) from
// yStart, with the last command ending at or after tEnd (tEnd > tBegin, yStart in [-1, 1]):
//  - random: a chain of moves without gaps; each target uniform in yRange, mean speed uniform in
//    speedRange, duration max(|dy| / speed, minMoveTime);
//  - intermittent: the same, with a gap of `pause` (a hold) after each move;
//  - sinusoid: half-cosine moves of duration period/2 alternating between mean - amplitude and
//    mean + amplitude, the first one from yStart to the extreme farther from it (ties: the upper).
//    From yStart = mean - amplitude and tBegin = 0 this chain is exactly
//    y = mean + amplitude sin(2 pi (t - T/4) / T);
//  - fixed: a move from yStart to config.y if they differ (at speedRange[0], at least
//    minMoveTime), then a hold command at config.y up to tEnd (so the file is never empty).
// All positions stay within [-1, 1]. Throws std::invalid_argument on bad arguments.
std::vector<MoveCommand> obstacleTrajectory(const ObstacleConfig& config, double tBegin,
                                            double tEnd, double yStart, double timeQuantum = 0.1);

// The startup kick of a fixed obstacle at y: two half-cosine moves, y -> y + amplitude -> y over
// `duration` (each half rounded to the quantum), starting at `start`. The bump goes to -y instead
// when y + amplitude > 1, so it always stays in [-1, 1]. Empty when disabled or amplitude 0.
std::vector<MoveCommand> startupKickMoves(const StartupKickConfig& kick, double y,
                                          double timeQuantum = 0.1);

// The obstacle's commands for a case: obstacleTrajectory(), except in fixed mode with an enabled
// kick that has not started by tBegin, where it is [move to y if yStart != y], the kick (delayed
// until that move ends, if they overlap), and a hold at y up to tEnd.
std::vector<MoveCommand> obstacleCommandsForCase(const CaseConfig& config, double tBegin,
                                                 double tEnd, double yStart,
                                                 double timeQuantum = 0.1);

}  // namespace perceptfoam
