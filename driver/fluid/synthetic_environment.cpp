#include "driver/fluid/synthetic_environment.hpp"

#include <cmath>
#include <cstdint>

#include "driver/core/numbers.hpp"
#include "driver/fluid/trajectory.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;

namespace {

// A deterministic standard-ish noise in [-1, 1) from two integers (splitmix64 finaliser).
double hashNoise(long index, int tap) {
  std::uint64_t z = static_cast<std::uint64_t>(index) * 0x9E3779B97F4A7C15ULL +
                    static_cast<std::uint64_t>(tap) * 0xBF58476D1CE4E5B9ULL + 0x94D049BB133111EBULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-52 - 1.0;
}

}  // namespace

SyntheticEnvironment::SyntheticEnvironment(fs::path dir, int taps, double sampleInterval,
                                           std::function<double(double)> obstacle)
    : dir_(std::move(dir)),
      taps_(taps),
      interval_(sampleInterval),
      obstacle_(std::move(obstacle)) {}

double SyntheticEnvironment::expectedDrag(double yTarget, double speed, double phase) {
  const double bestDistance = 0.65 + 0.25 * std::cos(phase);
  return 0.35 + 0.5 * std::pow(std::abs(yTarget) - bestDistance, 2) +
         0.5 * std::pow(speed - 0.35, 2);
}

Sample SyntheticEnvironment::sampleAt(long index, double y, double cd) const {
  Sample s;
  s.time = double(index) * interval_;
  s.agentY = y;
  s.agentCd = cd;
  // Lift that grows off the centreline and swings with the wake: held at y = 0 it is steady.
  s.agentCl = 0.8 * y * std::sin(wakePhase(s.time));
  s.obstacleCd = 1.3;
  const double late = obstacle_ ? obstacle_(s.time - kObstacleLag) : 0.0;
  if (obstacle_) {
    s.obstacleY = obstacle_(s.time);
    s.agentCd = 0.35 + 0.5 * (y - late) * (y - late) + 0.02 * std::sin(2 * s.time);
  }
  s.p.resize(static_cast<size_t>(taps_));
  for (int i = 0; i < taps_; ++i) {
    const double theta = 2 * M_PI * i / taps_;
    s.p[size_t(i)] = 0.6 * std::cos(theta) + 0.3 * y * std::sin(theta) +
                     0.2 * std::sin(2 * theta - wakePhase(s.time)) + 0.02 * hashNoise(index, i);
    if (obstacle_) s.p[size_t(i)] += 0.2 * late * std::sin(3 * theta);
  }
  return s;
}

std::vector<Sample> SyntheticEnvironment::reset() {
  fs::create_directories(dir_ / "commands");
  fs::remove(dir_ / "commands" / "agent.txt");
  commands_ = std::make_unique<CommandFileWriter>((dir_ / "commands" / "agent.txt").string());
  time_ = 0, agentY_ = 0;
  return {};
}

void SyntheticEnvironment::restoreState(double time) {
  const std::string path = (dir_ / "commands" / "agent.txt").string();
  fs::create_directories(dir_ / "commands");
  if (fs::exists(path)) truncateCommandFile(path, time);
  commands_ = std::make_unique<CommandFileWriter>(path);
  time_ = time;
  agentY_ = commands_->lastCommand() ? commands_->lastCommand()->yTarget : 0.0;
  // After the cut the last command ends at or before `time`; a state exists only at its end.
  if (commands_->lastCommand() && std::abs(commands_->lastCommand()->tEnd - time) > 1e-6)
    throw std::runtime_error(path + ": no saved state at t = " + formatNumber(time));
}

std::vector<Sample> SyntheticEnvironment::step(const AgentMove& move) {
  if (!commands_) throw std::logic_error("SyntheticEnvironment::step before reset()");
  const long first = std::lround(time_ / interval_);
  const long steps = std::max(1L, std::lround(std::ceil(move.duration / interval_ - 1e-9)));
  const MoveCommand command{time_, quantizeTime(time_ + double(steps) * interval_, interval_),
                            move.yTarget};
  commands_->append(command);
  const double duration = command.tEnd - command.tStart;
  const double speed = std::abs(move.yTarget - agentY_) / duration;
  const double base = expectedDrag(move.yTarget, speed, wakePhase(time_));
  std::vector<Sample> samples;
  for (long k = 1; k <= steps; ++k) {
    const double s = double(k) / double(steps);
    const double y = agentY_ + (move.yTarget - agentY_) * 0.5 * (1 - std::cos(M_PI * s));
    const long index = first + k;
    samples.push_back(sampleAt(index, y, base + 0.02 * std::sin(2 * double(index) * interval_)));
  }
  time_ = command.tEnd;
  agentY_ = move.yTarget;
  return samples;
}

}  // namespace perceptfoam
