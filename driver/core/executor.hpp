// Where a case's solver runs: executors start, watch and stop one solver run ("job").
//
//   local  a child process of the driver (the default), in its own process group
//   slurm  a batch job submitted with `sbatch`; the job script writes state files beside the
//          case (.slurm/<tag>.started, .rc), which the driver polls, with `squeue` as the
//          fallback for a job that ended without writing its exit status (cancelled, node lost)
//
// Both talk to the solver the same way: through the case folder (command and sample files), so
// the slurm executor needs the case on a file system the compute nodes share with the driver.
// Nothing here knows about OpenFOAM beyond "a shell command line run in a folder".
#pragma once

#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "driver/core/config_schema.hpp"
#include "driver/core/process.hpp"

namespace perceptfoam {

struct ExecutorConfig {
  std::string kind = "local";  // local | slurm
  // slurm resource requests (empty: the cluster's defaults)
  std::string partition;
  std::string timeLimit;  // sbatch --time, e.g. "02:00:00"
  int coresPerJob = 1;    // sbatch --cpus-per-task (one serial solver per core pays at 10k cells)
  std::vector<std::string> sbatchArgs;  // anything else, e.g. "--account=cfd"
  double pollInterval = 2.0;            // wall seconds between squeue checks
  double queueTimeout = 0.0;  // wall seconds a job may wait in the queue before it is cancelled
                              // and counts as failed (0: wait for ever)
  int maxParallel = 0;        // job arrays: at most this many tasks at once (0: no limit)
};

// The field table of an executor section ({"kind": "slurm", "partition": ...}).
const ConfigSchema<ExecutorConfig>& executorConfigSchema();
// Reads an executor section; unknown fields and values out of range are refused with
// "source: field 'x' ...".
ExecutorConfig parseExecutorConfig(const nlohmann::json& j, const std::string& source);
nlohmann::json toJson(const ExecutorConfig& c);
// `--executor` of the commands: "local", "slurm", or a JSON file holding an executor section.
ExecutorConfig executorFromOption(const std::string& option);

// One solver run: a shell command line in a working folder, output appended to a log.
struct JobSpec {
  std::filesystem::path workingDir;
  std::string commandLine;  // run by /bin/sh -c
  std::filesystem::path logPath;
  std::string name;  // shown in the queue (slurm job name)
};

class SolverJob {
 public:
  virtual ~SolverJob() = default;
  // Non-blocking. Once the job has ended the status stays the same.
  virtual ProcessStatus poll() = 0;
  // False while the job waits in a queue: a solver that has not started cannot be "hung".
  virtual bool started() = 0;
  // Stops the job (SIGTERM, then SIGKILL after graceSeconds) and returns its final status.
  virtual ProcessStatus terminate(double graceSeconds = 5.0) = 0;
  // "pid 1234" or "SLURM job 57_2", for messages.
  virtual std::string describe() const = 0;
  // Process id of a local job (fault-injection tests), -1 otherwise.
  virtual int pid() const { return -1; }
  // Waits up to timeoutSeconds (< 0: for ever); nullopt if the job is still running then.
  std::optional<ProcessStatus> waitFor(double timeoutSeconds);
};

class Executor {
 public:
  virtual ~Executor() = default;
  virtual std::unique_ptr<SolverJob> start(const JobSpec& spec) = 0;
  // Several independent runs at once (data sets, validation cases): one job array on SLURM.
  virtual std::vector<std::unique_ptr<SolverJob>> startAll(const std::vector<JobSpec>& specs);
};

std::unique_ptr<Executor> makeExecutor(const ExecutorConfig& config);

}  // namespace perceptfoam
