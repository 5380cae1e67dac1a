// The fluid environment on the real solver: overPimpleDyMFoam running continuously on a case
// written by `driver gen-case`, coupled through files (docs/formats.md):
//   driver -> solver   commands/agent.txt        one line appended per move
//   driver -> solver   commands/stop.txt         the time at which to write the fields and stop
//                                                (a move with saveStateAfter; writeAndStop FO)
//   solver -> driver   postProcessing/agentTaps/<t0>/samples.dat, one line per 0.1 time units
// The solver never runs past the last commanded time (the case has agent.waitForCommands
// true), so the driver can read the samples of a finished move and choose the next one
// without restarting anything.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "driver/core/command_file.hpp"
#include "driver/core/environment.hpp"
#include "driver/core/executor.hpp"
#include "driver/core/process.hpp"
#include "driver/core/sample_file.hpp"

namespace perceptfoam {

// "agent Cd = nan at t = 3.1" when a sample shows a diverged flow: a non-finite agent value or
// tap pressure, |Cd| or |Cl| above 100 (the obstacle's only when finite: a single-cylinder case
// has none), or a tap pressure above 1000 in magnitude (kinematic, U = D = 1: O(1) values).
std::optional<std::string> divergenceIn(const Sample& sample);
// The solver log's tail when it shows a floating-point exception (OpenFOAM's sigFpe trap).
std::optional<std::string> floatingPointExceptionIn(const std::filesystem::path& solverLog);

struct SolverRunOptions {
  double stallTimeout = 300.0;  // wall seconds without a new sample before "hung"
  std::string logName = "log.overPimpleDyMFoam";
  std::string sampleFunction = "agentTaps";  // the pressureTaps function object's name
  ExecutorConfig executor;                   // where the solver runs (local process, SLURM job)
};

// Meshes the case if it has no mesh yet (Allrun mesh). Throws SolverError with the log's tail.
void meshCase(const std::filesystem::path& caseDir);

// Times read back from folder names carry rounding far below one time step (a folder of t = 410
// may be named 409.9999999998835): compare them with this tolerance, never by name.
constexpr double kTimeTolerance = 1e-6;

// The number-named folders of a case (time folders, 0 included), with their times, in no order.
struct TimeFolder {
  double time;
  std::filesystem::path path;
};
std::vector<TimeFolder> timeFolders(const std::filesystem::path& dir);

// Latest written time of a case (0 when none), i.e. where a restart continues.
double latestWrittenTime(const std::filesystem::path& caseDir);

// Removes the sample folders postProcessing/<sampleFunction>/<t0> of solver runs that started at
// or after `time`. Call it before restarting a solver from `time`: the sampler writes
// <time>/samples.dat anew, truncating a file of that name under a reader's feet (a case killed
// twice before its first write restarts from 0 twice). Those samples are recomputed from the
// same fields.
void removeSamplesFrom(const std::filesystem::path& caseDir, const std::string& sampleFunction,
                       double time);

// The solver run of a case: overPimpleDyMFoam (continuing from the latest written time) with the
// case's runtime environment, output appended to the log.
JobSpec solverJobSpec(const std::filesystem::path& caseDir, const SolverRunOptions& options);
// Starts it through the options' executor.
std::unique_ptr<SolverJob> startSolver(const std::filesystem::path& caseDir,
                                       const SolverRunOptions& options);

// OpenFOAM only warns when a function object cannot be constructed and runs on without it. The
// samples are the point of a run, so the driver treats that warning in the solver log as fatal:
// returns the log's tail when it is there, nullopt otherwise.
std::optional<std::string> samplerLoadFailure(const std::filesystem::path& solverLog);

// The case's sample interval and other numbers, read from its perceptfoam.json.
struct CaseInfo {
  double sampleInterval = 0.1;
  double endTime = 0.0;
  double deltaT = 0.0;
  long cells = 0;
  int nTaps = 200;
  bool agentWaitsForCommands = false;
  double agentY0 = 0.0;
};
CaseInfo readCaseInfo(const std::filesystem::path& caseDir);

class OpenFoamEnvironment : public FluidEnvironment {
 public:
  OpenFoamEnvironment(std::filesystem::path caseDir, SolverRunOptions options = {});
  ~OpenFoamEnvironment() override;

  std::vector<Sample> reset() override;
  std::vector<Sample> step(const AgentMove& move) override;
  void restoreState(double time) override;
  double time() const override { return time_; }
  double agentY() const override { return agentY_; }
  void close() override;

  // Wall seconds without a new sample before the solver counts as hung.
  void setStallTimeout(double seconds) { options_.stallTimeout = seconds; }

  // Saved states (time folders written by saveStateAfter moves) kept on disk besides the newest;
  // older ones are deleted after each save. The initial state (folder 0) is always kept.
  void setKeptSavedStates(int count) { keptSavedStates_ = count; }

  // Number of solver starts (reset, restoreState, the restart after each saved state).
  int solverStarts() const { return solverStarts_; }

  // Process id of the running solver (-1 when none or not local), for fault-injection tests.
  int solverPid() const { return solver_ ? solver_->pid() : -1; }
  // "pid 123" / "SLURM job 45" of the running solver ("" when none).

  // Wall seconds spent waiting for the solver in step() (the rest is the caller's).

 private:
  // Reads new samples until one at `untilTime` arrives; throws SolverError if the solver exits
  // or stalls first.
  std::vector<Sample> waitForSamples(double untilTime);
  // Starts the solver from the latest written time, following the samples it writes after what
  // is on disk now.
  void startSolverHere();
  // After the sample at the end of a saveStateAfter move: waits for the solver to write its
  // fields and stop, checks the time folder, deletes saved states beyond keptSavedStates_.
  void finishSavedState(double time);

  std::filesystem::path caseDir_;
  SolverRunOptions options_;
  CaseInfo info_;
  std::unique_ptr<SolverJob> solver_;
  std::unique_ptr<SampleTail> tail_;
  std::unique_ptr<CommandFileWriter> commands_;
  double time_ = 0.0;
  double agentY_ = 0.0;
  int keptSavedStates_ = 1;
  int solverStarts_ = 0;
  std::vector<double> savedStates_;  // times of the saved states this object wrote, oldest first
};

}  // namespace perceptfoam
