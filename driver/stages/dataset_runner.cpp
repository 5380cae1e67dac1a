#include "driver/stages/dataset_runner.hpp"

#include <atomic>
#include <fstream>
#include <iostream>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "driver/core/dataset.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/run_lock.hpp"
#include "driver/core/sample_file.hpp"
#include "driver/fluid/case_writer.hpp"
#include "driver/fluid/simulate.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;

DataSetPlan dataSetPlan(const std::string& preset) {
  DataSetPlan plan;
  plan.preset = preset;
  if (preset == "reduced") {
    plan.trainLength = 1000;
    plan.testLength = 100;
  } else if (preset == "paper") {
    plan.trainLength = 5000;
    plan.testLength = 500;
  } else if (preset == "tiny") {  // CI: a few time units of each set
    plan.trainLength = 10;        // 100 samples: room for a few pretraining windows of 10
    plan.testLength = 5;
    plan.transient = 1;
    plan.pause = 1.5;  // test2 (seed 3) then holds twice, once whole between two moves
    // The kick (t 0-6) would outlast the 1-unit transient and move test4's "fixed" obstacle.
    plan.startupKick = false;
  } else {
    throw ConfigError("dataset: unknown --preset '" + preset + "' (allowed: reduced, paper, tiny)");
  }
  return plan;
}

std::vector<DataSetSpec> dataSetSpecs(const DataSetPlan& plan,
                                      const std::vector<std::string>& names) {
  auto spec = [&](const std::string& name, const std::string& mode, std::uint64_t seed,
                  double length) {
    nlohmann::json config = {{"preset", plan.mesh},
                             {"endTime", plan.transient + length},
                             {"writeInterval", std::min(10.0, plan.transient + length)},
                             {"obstacle", {{"mode", mode}, {"seed", seed}, {"pause", plan.pause}}},
                             {"startupKick", {{"enabled", plan.startupKick}}}};
    return DataSetSpec{name, parseCaseConfig(config, "dataset " + name), plan.transient};
  };
  const std::vector<DataSetSpec> all = {
      spec("train", "random", 1, plan.trainLength),
      spec("test1", "random", 2, plan.testLength),
      spec("test2", "intermittent", 3, plan.testLength),
      spec("test3", "sinusoid", 4, plan.testLength),
      spec("test4", "fixed", 5, plan.testLength),
  };
  std::vector<DataSetSpec> chosen;
  for (const std::string& name : names) {
    if (name == "all") return all;
    bool found = false;
    for (const DataSetSpec& s : all) {
      if (s.name == name) {
        chosen.push_back(s);
        found = true;
      }
    }
    if (!found) {
      throw ConfigError("dataset: unknown set '" + name +
                        "' (allowed: train, test1, test2, test3, test4, all)");
    }
  }
  return chosen;
}

namespace {

// The set's case folder: written if absent, refused if it holds another config.
fs::path prepareCase(const DataSetSpec& spec, const DataSetRunOptions& options) {
  const fs::path caseDir = options.outDir / spec.name;
  const nlohmann::json wanted = toJson(spec.config);
  if (fs::exists(caseDir / "perceptfoam.json")) {
    const nlohmann::json existing = toJson(readCaseConfig(caseDir));
    if (existing != wanted) {
      throw std::runtime_error(caseDir.string() +
                               " holds a case with another config; remove it or choose another "
                               "--out (existing: " +
                               existing.dump() + ")");
    }
  } else {
    writeCase(spec.config, caseDir, defaultCaseWriterOptions());
  }
  return caseDir;
}

// Appends one line to OUT/events.jsonl (restarts after solver failures).
void logEvent(const fs::path& outDir, const nlohmann::json& event) {
  static std::mutex mutex;
  const std::lock_guard<std::mutex> lock(mutex);
  std::ofstream out(outDir / "events.jsonl", std::ios::app);
  out << event.dump() << "\n";
}

// Runs (or resumes) one set's case and writes its data file without the transient. `started`:
// its solver, already submitted with the others (a job array), or null.
fs::path makeDataSet(const DataSetSpec& spec, const DataSetRunOptions& options,
                     std::shared_ptr<SolverJob> started) {
  const fs::path caseDir = prepareCase(spec, options);
  const nlohmann::json wanted = toJson(spec.config);

  SimulateOptions simulate;
  simulate.label = spec.name;
  simulate.run.stallTimeout = options.stallTimeout;
  simulate.run.executor = options.executor;
  simulate.commandLine = options.commandLine;
  simulate.startedSolver = std::move(started);
  for (int attempt = 0;; ++attempt) {
    try {
      simulateCase(caseDir, simulate);
      break;
    } catch (const SolverDiverged&) {
      throw;  // a restart from the same fields would diverge the same way
    } catch (const SolverError& e) {
      if (attempt >= options.retries) throw;
      const double restart = latestWrittenTime(caseDir);
      std::cerr << "dataset: " << spec.name << ": " << e.what() << "\ndataset: " << spec.name
                << ": restarting the solver from t = " << restart << " (retry " << attempt + 1
                << " of " << options.retries << ")" << std::endl;
      logEvent(options.outDir, {{"event", "solver_restarted"},
                                {"set", spec.name},
                                {"restart_time", restart},
                                {"retry", attempt + 1},
                                {"error", std::string(e.what()).substr(0, 2000)}});
      simulate.startedSolver.reset();
    }
  }

  MergedSamples merged = readMergedSamples((caseDir / "postProcessing" / "agentTaps").string());
  std::vector<Sample> kept;
  for (Sample& s : merged.samples) {
    if (s.time > spec.transient + 1e-9) kept.push_back(std::move(s));
  }
  std::ifstream in(caseDir / "perceptfoam.json");
  const nlohmann::json description = nlohmann::json::parse(in);
  nlohmann::json manifest = makeManifest(wanted, spec.config.obstacle.seed, options.commandLine);
  manifest["dataSet"] = {{"name", spec.name},
                         {"obstacleMode", spec.config.obstacle.mode},
                         {"transientDiscarded", spec.transient},
                         {"samples", kept.size()},
                         {"case", fs::absolute(caseDir).string()}};
  manifest["derived"] = description.at("derived");
  manifest["executor"] = toJson(options.executor);
  const fs::path dataFile = options.outDir / (spec.name + ".h5");
  writeDataSet(dataFile.string(), kept, manifest);
  writeJsonAtomically(dataFile.string() + ".manifest.json", manifest);
  std::cerr << "dataset: wrote " << dataFile.string() << " (" << kept.size() << " samples after "
            << spec.transient << " units of transient)" << std::endl;
  return dataFile;
}

// SLURM: every unfinished set's solver in one job array (meshing runs here first, on the node
// the driver runs on). Sets already simulated to their end get no task.
std::vector<std::shared_ptr<SolverJob>> submitArray(const std::vector<DataSetSpec>& specs,
                                                    const DataSetRunOptions& options) {
  std::vector<std::shared_ptr<SolverJob>> started(specs.size());
  std::vector<JobSpec> jobs;
  std::vector<size_t> which;
  SolverRunOptions run;
  run.executor = options.executor;
  for (size_t i = 0; i < specs.size(); ++i) {
    const fs::path caseDir = prepareCase(specs[i], options);
    meshCase(caseDir);
    const double restart = latestWrittenTime(caseDir);
    if (restart >= specs[i].config.endTime - 1e-9) continue;
    removeSamplesFrom(caseDir, run.sampleFunction, restart);  // before the task can write them
    jobs.push_back(solverJobSpec(caseDir, run));
    which.push_back(i);
  }
  if (jobs.empty()) return started;
  ExecutorConfig executor = options.executor;
  if (executor.maxParallel == 0 && options.jobs > 0) executor.maxParallel = options.jobs;
  std::vector<std::unique_ptr<SolverJob>> submitted = makeExecutor(executor)->startAll(jobs);
  for (size_t k = 0; k < which.size(); ++k) {
    std::cerr << "dataset: " << specs[which[k]].name << ": " << submitted[k]->describe()
              << std::endl;
    started[which[k]] = std::move(submitted[k]);
  }
  return started;
}

}  // namespace

std::vector<fs::path> makeDataSets(const std::vector<DataSetSpec>& specs,
                                   const DataSetRunOptions& options) {
  fs::create_directories(options.outDir);
  std::vector<fs::path> files(specs.size());
  std::vector<std::string> errors(specs.size());
  std::vector<RunLock> locks;  // one invocation per set: OUT/<set>
  for (const DataSetSpec& spec : specs)
    locks.emplace_back((options.outDir / spec.name).string(), options.commandLine);
  const bool slurm = options.executor.kind == "slurm";
  std::vector<std::shared_ptr<SolverJob>> started(specs.size());
  if (slurm) started = submitArray(specs, options);
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    for (std::size_t i = next++; i < specs.size(); i = next++) {
      try {
        files[i] = makeDataSet(specs[i], options, started[i]);
      } catch (const std::exception& e) {
        errors[i] = specs[i].name + ": " + e.what();
        std::cerr << "dataset: " << errors[i] << std::endl;
      }
    }
  };
  std::vector<std::thread> workers;
  // On SLURM the cluster runs the solvers: the driver watches every set at once.
  const int watchers = slurm ? int(specs.size()) : std::max(1, options.jobs);
  for (int j = 0; j < watchers; ++j) workers.emplace_back(worker);
  for (std::thread& w : workers) w.join();
  std::string failed;
  for (const std::string& e : errors) {
    if (!e.empty()) failed += "\n  " + e;
  }
  if (!failed.empty()) {
    throw std::runtime_error("dataset: some sets failed (run the same command again to resume):" +
                             failed);
  }
  return files;
}

}  // namespace perceptfoam
