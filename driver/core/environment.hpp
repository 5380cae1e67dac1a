// The narrow interface between the learning stages and the fluid.
//
// Pretraining, perception and PPO see only this: an environment that is reset once, then moved
// one agent command at a time, returning the pressure-tap samples taken during the move. The
// OpenFOAM implementation (openfoam_environment.hpp) runs the real solver; a test or a PPO sanity
// check can implement it with a cheap synthetic model.
#pragma once

#include <stdexcept>
#include <vector>

#include "driver/core/sample_file.hpp"

namespace perceptfoam {

// What a step may throw (the OpenFOAM environment; a synthetic one never fails).
// A solver that died, hung or could not start; the message carries the tail of its log.
class SolverError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A solver whose flow blew up (non-finite or absurd forces or pressures in its samples, or a
// floating-point exception). Retrying from the same state would repeat it exactly, so callers
// stop with this message rather than retry; the usual cure is a smaller time step (maxCourant).
class SolverDiverged : public SolverError {
 public:
  using SolverError::SolverError;
};

// One agent action in physical terms: move to yTarget, taking `duration` time units, along the
// half-cosine profile. duration is rounded up to a whole number of sample intervals.
struct AgentMove {
  double yTarget = 0.0;
  double duration = 1.0;
  // Make the state at the end of this move durable, so that restoreState(end time) can return to
  // it later, also from another process after a crash (an RL episode ends with such a move).
  bool saveStateAfter = false;
};

class FluidEnvironment {
 public:
  virtual ~FluidEnvironment() = default;

  // Starts the environment from its initial state and returns the samples already available
  // (possibly none). Called once before the first step.
  virtual std::vector<Sample> reset() = 0;

  // Performs one move and returns the samples taken during it: times in (t0, t0 + duration],
  // where t0 = time() before the call. Blocks until they exist.
  virtual std::vector<Sample> step(const AgentMove& move) = 0;

  // Returns to the state saved at `time` by a move with saveStateAfter (in this run or an earlier
  // one), discarding everything after it, and returns no samples: the caller kept those it
  // needs. Used instead of reset() to resume, and to redo an episode after a solver failure.
  virtual void restoreState(double time) = 0;

  // Simulated time up to which samples have been returned.
  virtual double time() const = 0;

  // Agent position at time() (the target of the last move).
  virtual double agentY() const = 0;

  // Stops whatever runs behind the environment; further steps are errors.
  virtual void close() = 0;
};

}  // namespace perceptfoam
