// Environments for the stages, made without the stages knowing the fluid's files. A stage names
// the kind of environment and the flow; the factory makes an environment in a folder, writes the
// case a flow is developed in, forks a run's folder from a saved state, and keeps a standalone
// copy of a saved state for the figures. So rl (and any later stage) includes this header and
// the environment interface, never a case writer or OpenFOAM's folder layout.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "driver/core/environment.hpp"
#include "driver/core/executor.hpp"

namespace perceptfoam {

struct FlowSpec {
  std::string environment = "openfoam";  // openfoam (the real solver) | synthetic (a model wake)
  std::string mesh = "small";            // mesh preset of the case
  double Re = 100;
  // The obstacle: fixed on the centreline (with the start-up kick that starts the shedding), or
  // a random chain of moves as in the data sets (targets in [-1, 1], speeds 0.2-0.4, seed
  // obstacleSeed), written up to obstacleUntil (then held).
  std::string obstacleMode = "fixed";
  std::uint64_t obstacleSeed = 1;
  double obstacleUntil = 20000;
  double stallTimeout = 600;  // wall seconds without a new sample before a solver counts as hung
  ExecutorConfig executor;    // where the solvers run
};

class FlowFactory {
 public:
  explicit FlowFactory(FlowSpec spec) : spec_(std::move(spec)) {}

  // The environment whose folder is `dir` (a case folder for openfoam).
  std::unique_ptr<FluidEnvironment> make(const std::filesystem::path& dir) const;

  // Writes, in `dir` (replacing an unfinished attempt), the case a flow is developed in: the
  // spec's mesh and Re, the agent waiting for commands, no end time (the driver ends the run).
  // Nothing for the synthetic environment, which needs no case.
  void writeDevelopingCase(const std::filesystem::path& dir) const;

  // `to` becomes the folder `from` was at its saved state `time`: everything but later time
  // folders, samples and logs (the restored solver writes its own).
  void fork(const std::filesystem::path& from, const std::filesystem::path& to, double time) const;

  // Copies into `to` a standalone case of `from`'s saved state at `time` (its system, constant
  // and that time folder), for figures. Nothing for the synthetic environment.
  void snapshot(const std::filesystem::path& from, const std::filesystem::path& to,
                double time) const;

  // The obstacle's y at any time: the trajectory the cases of this spec are written with.
  std::function<double(double)> obstaclePosition() const;

  const FlowSpec& spec() const { return spec_; }

 private:
  FlowSpec spec_;
};

}  // namespace perceptfoam
