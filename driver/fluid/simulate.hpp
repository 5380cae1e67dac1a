// `driver simulate`: run a generated case to its endTime and write what the taps sampled.
//
// Resumable: a run that is killed restarts from OpenFOAM's last written time (the case has
// startFrom latestTime) and the samples of all runs are merged by sample index, so the data file
// has no gap and no duplicate. Progress (simulated time, wall time, ETA) goes to stderr and, one
// JSON object per line, to CASE/progress.jsonl.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "driver/fluid/openfoam_environment.hpp"

namespace perceptfoam {

struct SimulateOptions {
  std::string output;  // data file; default CASE/samples.h5
  std::string label;   // shown in progress lines (several runs side by side)
  bool live = false;   // feed the agent's moves one by one (coupling)
  SolverRunOptions run;
  // A solver already started for this case by the caller (e.g. one task of a SLURM job array
  // for several data sets); null: simulateCase starts one through run.executor.
  std::shared_ptr<SolverJob> startedSolver;
  std::vector<std::string> commandLine;  // for the manifest
};

struct SimulateResult {
  std::filesystem::path dataFile;
  std::size_t samples = 0;
  double wallSeconds = 0.0;
  double simulatedTime = 0.0;  // simulated in this call (not counting earlier runs)
};

SimulateResult simulateCase(const std::filesystem::path& caseDir, const SimulateOptions& options);

}  // namespace perceptfoam
