#include "driver/fluid/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>

#include "driver/core/numbers.hpp"

namespace perceptfoam {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Uniform doubles from mt19937_64 with a fixed recipe (the top 53 bits / 2^53, in [0, 1)),
// identical on every standard library.
class UniformStream {
 public:
  explicit UniformStream(std::uint64_t seed) : engine_(seed) {}
  double next() { return double(engine_() >> 11) * 0x1.0p-53; }
  double between(double lo, double hi) { return lo + (hi - lo) * next(); }

 private:
  std::mt19937_64 engine_;
};

// Times on the quantum grid are handled as integer ticks and converted once, so long chains do not
// accumulate round-off.
class TimeGrid {
 public:
  explicit TimeGrid(double quantum) : quantum_(quantum) {
    if (!(quantum > 0) || !std::isfinite(quantum)) {
      throw std::invalid_argument("time quantum must be > 0, got " + formatNumber(quantum));
    }
  }
  double time(long long tick) const { return gridTime(tick, quantum_); }
  long long nearest(double t) const { return std::llround(t / quantum_); }
  long long up(double t) const { return (long long)std::ceil(t / quantum_ - 1e-9); }
  // Duration in ticks, rounded up, at least one tick.
  long long ticksFor(double duration) const { return std::max(1LL, up(duration)); }

 private:
  double quantum_;
};

void checkArguments(double tBegin, double tEnd, double yStart) {
  if (!std::isfinite(tBegin) || !std::isfinite(tEnd) || !(tEnd > tBegin)) {
    throw std::invalid_argument("trajectory: need finite tBegin < tEnd, got tBegin = " +
                                formatNumber(tBegin) + ", tEnd = " + formatNumber(tEnd));
  }
  if (!(yStart >= -1 && yStart <= 1)) {
    throw std::invalid_argument("trajectory: yStart = " + formatNumber(yStart) +
                                " is outside [-1, 1]");
  }
}

void appendHoldUntil(std::vector<MoveCommand>& commands, const TimeGrid& grid, long long tick,
                     double tEnd, double y) {
  long long endTick = std::max(grid.up(tEnd), tick + 1);
  if (commands.empty() || commands.back().tEnd < tEnd) {
    commands.push_back({grid.time(tick), grid.time(endTick), y});
  }
}

}  // namespace

HalfCosineTrajectory::HalfCosineTrajectory(std::vector<MoveCommand> commands, double y0)
    : commands_(std::move(commands)), y0_(y0) {
  constexpr double kAny = std::numeric_limits<double>::infinity();
  startY_.reserve(commands_.size());
  for (size_t i = 0; i < commands_.size(); ++i) {
    std::string problem =
        moveCommandProblem(commands_[i], i ? &commands_[i - 1] : nullptr, -kAny, kAny);
    if (!problem.empty()) {
      throw std::invalid_argument("trajectory command " + std::to_string(i) + ": " + problem);
    }
    startY_.push_back(i ? commands_[i - 1].yTarget : y0_);
  }
}

long HalfCosineTrajectory::commandAt(double t) const {
  auto it = std::upper_bound(commands_.begin(), commands_.end(), t,
                             [](double time, const MoveCommand& c) { return time < c.tStart; });
  return long(it - commands_.begin()) - 1;
}

double HalfCosineTrajectory::position(double t) const {
  long i = commandAt(t);
  if (i < 0) return y0_;
  const MoveCommand& c = commands_[size_t(i)];
  if (t >= c.tEnd) return c.yTarget;
  double s = (t - c.tStart) / (c.tEnd - c.tStart);
  double from = startY_[size_t(i)];
  return from + (c.yTarget - from) * (1.0 - std::cos(kPi * s)) / 2.0;
}

double HalfCosineTrajectory::velocity(double t) const {
  long i = commandAt(t);
  if (i < 0) return 0.0;
  const MoveCommand& c = commands_[size_t(i)];
  if (t >= c.tEnd || t <= c.tStart) return 0.0;
  double duration = c.tEnd - c.tStart;
  double s = (t - c.tStart) / duration;
  return (c.yTarget - startY_[size_t(i)]) * kPi / (2.0 * duration) * std::sin(kPi * s);
}

double halfCosinePosition(const std::vector<MoveCommand>& commands, double y0, double t) {
  return HalfCosineTrajectory(commands, y0).position(t);
}

double quantizeTime(double t, double quantum) {
  TimeGrid grid(quantum);
  return grid.time(grid.nearest(t));
}

MoveCommand moveAtSpeed(double tStart, double yFrom, double yTarget, double meanSpeed,
                        double minDuration, double timeQuantum) {
  if (!(meanSpeed > 0)) {
    throw std::invalid_argument("moveAtSpeed: mean speed must be > 0, got " +
                                formatNumber(meanSpeed));
  }
  TimeGrid grid(timeQuantum);
  long long start = grid.nearest(tStart);
  double duration = std::max(std::fabs(yTarget - yFrom) / meanSpeed, minDuration);
  return {grid.time(start), grid.time(start + grid.ticksFor(duration)), yTarget};
}

std::vector<MoveCommand> obstacleTrajectory(const ObstacleConfig& config, double tBegin,
                                            double tEnd, double yStart, double timeQuantum) {
  checkArguments(tBegin, tEnd, yStart);
  TimeGrid grid(timeQuantum);
  long long tick = grid.up(tBegin);
  std::vector<MoveCommand> commands;

  if (config.mode == "random" || config.mode == "intermittent") {
    UniformStream uniform(config.seed);
    long long pauseTicks = config.mode == "intermittent" ? grid.nearest(config.pause) : 0;
    double y = yStart;
    while (commands.empty() || commands.back().tEnd < tEnd) {
      // Always two draws per move, target first, so a trajectory is a prefix of a longer one.
      double target = uniform.between(config.yRange[0], config.yRange[1]);
      double speed = uniform.between(config.speedRange[0], config.speedRange[1]);
      double duration = std::max(std::fabs(target - y) / speed, config.minMoveTime);
      long long endTick = tick + grid.ticksFor(duration);
      commands.push_back({grid.time(tick), grid.time(endTick), target});
      y = target;
      tick = endTick + pauseTicks;
    }
  } else if (config.mode == "sinusoid") {
    double low = config.sinusoidMean - config.sinusoidAmplitude;
    double high = config.sinusoidMean + config.sinusoidAmplitude;
    // Each half period rounded to the nearest quantum (exact when period/2 is a multiple of it).
    long long halfTicks = std::max(1LL, grid.nearest(config.sinusoidPeriod / 2.0));
    bool upward = std::fabs(high - yStart) >= std::fabs(yStart - low);
    while (commands.empty() || commands.back().tEnd < tEnd) {
      commands.push_back({grid.time(tick), grid.time(tick + halfTicks), upward ? high : low});
      upward = !upward;
      tick += halfTicks;
    }
  } else if (config.mode == "fixed") {
    if (yStart != config.y) {
      commands.push_back(moveAtSpeed(grid.time(tick), yStart, config.y, config.speedRange[0],
                                     config.minMoveTime, timeQuantum));
      tick = grid.nearest(commands.back().tEnd);
    }
    appendHoldUntil(commands, grid, tick, tEnd, config.y);
  } else {
    throw std::invalid_argument("obstacleTrajectory: unknown mode '" + config.mode + "'");
  }
  return commands;
}

std::vector<MoveCommand> startupKickMoves(const StartupKickConfig& kick, double y,
                                          double timeQuantum) {
  if (!kick.enabled || kick.amplitude == 0) return {};
  TimeGrid grid(timeQuantum);
  double peak = y + kick.amplitude <= 1 ? y + kick.amplitude : y - kick.amplitude;
  long long start = grid.nearest(kick.start);
  long long half = std::max(1LL, grid.nearest(kick.duration / 2.0));
  return {{grid.time(start), grid.time(start + half), peak},
          {grid.time(start + half), grid.time(start + 2 * half), y}};
}

std::vector<MoveCommand> obstacleCommandsForCase(const CaseConfig& config, double tBegin,
                                                 double tEnd, double yStart, double timeQuantum) {
  const ObstacleConfig& obstacle = config.obstacle;
  const StartupKickConfig& kick = config.startupKick;
  bool kickApplies = obstacle.mode == "fixed" && kick.enabled && kick.amplitude > 0 &&
                     kick.start >= tBegin - 1e-9 * timeQuantum;
  if (!kickApplies) return obstacleTrajectory(obstacle, tBegin, tEnd, yStart, timeQuantum);

  checkArguments(tBegin, tEnd, yStart);
  TimeGrid grid(timeQuantum);
  std::vector<MoveCommand> commands;
  long long tick = grid.up(tBegin);
  if (yStart != obstacle.y) {
    commands.push_back(moveAtSpeed(grid.time(tick), yStart, obstacle.y, obstacle.speedRange[0],
                                   obstacle.minMoveTime, timeQuantum));
    tick = grid.nearest(commands.back().tEnd);
  }
  StartupKickConfig delayed = kick;
  delayed.start = grid.time(std::max(grid.nearest(kick.start), tick));
  for (const MoveCommand& move : startupKickMoves(delayed, obstacle.y, timeQuantum)) {
    commands.push_back(move);
  }
  tick = grid.nearest(commands.back().tEnd);
  appendHoldUntil(commands, grid, tick, tEnd, obstacle.y);
  return commands;
}

}  // namespace perceptfoam
