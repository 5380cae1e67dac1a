// `driver dataset`: the paper's data sets (docs/paper.md section 2), each made by running the
// two-cylinder case with the agent held on the centreline and the obstacle moving in one of four
// modes:
//
//   train  random oscillation, seed 1   pretraining (unlabelled) and perception training
//   test1  random oscillation, seed 2   perception test
//   test2  intermittent (5-unit pause after each move), seed 3
//   test3  one-sided sinusoid y = 0.5 + 0.5 sin(2 pi (t - T/4) / T), T = 20
//   test4  fixed on the centreline
//
// Each set is one case folder OUT/<set>/ (resumable: run the same command again after a kill)
// and one data file OUT/<set>.h5 holding the samples after the developed-flow transient, with a
// manifest. Sets run side by side with --jobs N, one serial solver per core, or, with the slurm
// executor, as one job array (task i = set i) whose tasks the driver watches from the login node.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "driver/core/executor.hpp"
#include "driver/fluid/case_config.hpp"

namespace perceptfoam {

struct DataSetSpec {
  std::string name;   // train, test1, ...
  CaseConfig config;  // the case that produces it
  double transient;   // simulated time discarded at the start
};

struct DataSetPlan {
  std::string preset = "reduced";  // reduced | paper
  std::string mesh = "small";      // mesh preset of every case
  double trainLength = 1000;       // simulated units kept, after the transient
  double testLength = 100;
  double transient = 50;
  double pause = 5;         // test2 (intermittent): hold after each move
  bool startupKick = true;  // test4 (fixed): the obstacle's startup bump (t 0-6, in the transient)
};

// The plan of a named preset: reduced = 1,000-unit training set and 100-unit test sets (hours
// on this machine); paper = 5,000 and 500 units (the paper's lengths); tiny = 10 and 5 units
// after a 1-unit transient, test2 pausing 1.5 units, test4 without the startup kick (CI: 35
// simulated units, minutes on 2 cores; tests/solver/dataset_e2e_test.cpp).
DataSetPlan dataSetPlan(const std::string& preset);

// The five sets of a plan, or the named ones ("all" = every set).
std::vector<DataSetSpec> dataSetSpecs(const DataSetPlan& plan,
                                      const std::vector<std::string>& names);

struct DataSetRunOptions {
  std::filesystem::path outDir;
  int jobs = 1;  // local: sets side by side; slurm: the job array's limit (0 = all at once)
  double stallTimeout = 600;
  // A solver that dies, hangs or is cancelled is restarted from the case's last written time
  // this many times (the merged samples have no gap either way), then the set fails.
  int retries = 2;
  ExecutorConfig executor;
  std::vector<std::string> commandLine;
};

// Makes (or resumes) each set; returns the data files written.
std::vector<std::filesystem::path> makeDataSets(const std::vector<DataSetSpec>& specs,
                                                const DataSetRunOptions& options);

}  // namespace perceptfoam
