#include "driver/fluid/simulate.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <thread>

#include "driver/core/dataset.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/numbers.hpp"
#include "driver/fluid/case_config.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

// Progress of a run: one line to stderr, one JSON object per line to CASE/progress.jsonl.
class ProgressReporter {
 public:
  ProgressReporter(const fs::path& caseDir, const std::string& label, double startTime,
                   double endTime)
      : log_(caseDir / "progress.jsonl", std::ios::app),
        prefix_(label.empty() ? "simulate: " : "simulate [" + label + "]: "),
        startTime_(startTime),
        endTime_(endTime),
        start_(Clock::now()) {}

  void report(double simTime, std::size_t samples, bool force = false) {
    const double wall = std::chrono::duration<double>(Clock::now() - start_).count();
    if (!force && wall - lastReport_ < 5.0) return;
    lastReport_ = wall;
    const double done = simTime - startTime_;
    const double perUnit = done > 0 ? wall / done : 0.0;
    const double eta = perUnit * std::max(0.0, endTime_ - simTime);
    char line[256];
    std::snprintf(line, sizeof line,
                  "%st = %.1f / %.1f  wall %.0f s  %.2f wall-s per unit  ETA %.0f s  "
                  "samples %zu",
                  prefix_.c_str(), simTime, endTime_, wall, perUnit, eta, samples);
    std::cerr << line << std::endl;
    log_ << nlohmann::json{{"time", simTime},     {"endTime", endTime_},
                           {"wallSeconds", wall}, {"wallSecondsPerUnit", perUnit},
                           {"etaSeconds", eta},   {"samples", samples}}
                .dump()
         << std::endl;
  }

 private:
  std::ofstream log_;
  std::string prefix_;
  double startTime_, endTime_;
  Clock::time_point start_;
  double lastReport_ = -1e9;
};

// The agent's scripted moves, sent one at a time through the coupling interface; gaps between
// moves and the rest of the run are holds, sent in steps of at most one time unit so that the
// progress line moves.
void runLive(const fs::path& caseDir, const SimulateOptions& options, const CaseConfig& config,
             ProgressReporter& progress, std::size_t& sampleCount) {
  OpenFoamEnvironment environment(caseDir, options.run);
  sampleCount += environment.reset().size();
  auto holdUntil = [&](double t) {
    while (environment.time() < t - 1e-9) {
      const double duration = std::min(1.0, t - environment.time());
      sampleCount += environment.step({environment.agentY(), duration}).size();
      progress.report(environment.time(), sampleCount);
    }
  };
  for (const MoveCommand& command : config.agent.commands) {
    if (command.tEnd <= environment.time() + 1e-9) continue;  // replayed from the file on resume
    holdUntil(command.tStart);
    sampleCount += environment.step({command.yTarget, command.tEnd - environment.time()}).size();
    progress.report(environment.time(), sampleCount, true);
  }
  holdUntil(config.endTime);
  environment.close();
}

// The solver runs to endTime on its own; the driver watches its samples for progress and stalls.
void runToEnd(const fs::path& caseDir, const SimulateOptions& options, const CaseInfo& info,
              double restartTime, ProgressReporter& progress, std::size_t& sampleCount) {
  SampleTail tail((caseDir / "postProcessing" / options.run.sampleFunction).string());
  // The restarted solver rewrites the samples from restartTime on (unless the caller started it).
  if (!options.startedSolver) removeSamplesFrom(caseDir, options.run.sampleFunction, restartTime);
  tail.poll();  // samples of earlier runs: progress counts this run's
  const std::optional<long long> firstIndex = tail.lastIndex();
  std::shared_ptr<SolverJob> solver = options.startedSolver;
  if (!solver) solver = startSolver(caseDir, options.run);
  Clock::time_point lastSample = Clock::now();
  double simTime = restartTime;
  const fs::path log = caseDir / options.run.logName;
  while (true) {
    const std::vector<Sample> fresh = tail.poll();
    for (const Sample& sample : fresh) {
      if (const std::optional<std::string> blowUp = divergenceIn(sample)) {
        solver->terminate();
        throw SolverDiverged("the flow in " + caseDir.string() + " diverged: " + *blowUp +
                             "; a smaller time step (maxCourant, deltaT) is the usual cure");
      }
    }
    if (!fresh.empty()) {
      lastSample = Clock::now();
      simTime = fresh.back().time;
      sampleCount += fresh.size();
      progress.report(simTime, sampleCount);
    }
    if (!tail.lastIndex() || tail.lastIndex() == firstIndex) {
      if (const std::optional<std::string> failure = samplerLoadFailure(log)) {
        solver->terminate();
        throw SolverError("the pressureTaps function object of " + caseDir.string() +
                          " did not load, so the run would sample nothing; solver log:\n" +
                          *failure);
      }
    }
    const ProcessStatus status = solver->poll();
    if (status.running() && !solver->started()) lastSample = Clock::now();  // queued, not hung
    if (!status.running()) {
      sampleCount += tail.poll().size();
      if (status.succeeded()) return;
      if (const std::optional<std::string> fpe = floatingPointExceptionIn(log))
        throw SolverDiverged("the flow in " + caseDir.string() +
                             " diverged: the solver stopped on a floating-point exception at t = " +
                             formatNumber(simTime) +
                             "; a smaller time step (maxCourant, deltaT) is the usual cure; " +
                             "last lines of " + log.string() + ":\n" + *fpe);
      throw SolverError("solver in " + caseDir.string() + " " + status.describe() +
                        " at t = " + formatNumber(simTime) + "; last lines of " + log.string() +
                        ":\n" + tailOfFile(log.string(), 30));
    }
    if (std::chrono::duration<double>(Clock::now() - lastSample).count() >
            options.run.stallTimeout &&
        simTime < info.endTime - 1e-9) {
      solver->terminate();
      throw SolverError("solver in " + caseDir.string() + " produced no sample for " +
                        formatNumber(options.run.stallTimeout) + " wall seconds after t = " +
                        formatNumber(simTime) + " (hung?) and was stopped; last lines of " +
                        log.string() + ":\n" + tailOfFile(log.string(), 30));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

}  // namespace

SimulateResult simulateCase(const fs::path& caseDir, const SimulateOptions& options) {
  const CaseInfo info = readCaseInfo(caseDir);
  std::ifstream descriptionFile(caseDir / "perceptfoam.json");
  const nlohmann::json description = nlohmann::json::parse(descriptionFile);
  const CaseConfig config =
      parseCaseConfig(description.at("config"), (caseDir / "perceptfoam.json").string());

  const Clock::time_point start = Clock::now();
  meshCase(caseDir);
  const double restartTime = latestWrittenTime(caseDir);
  std::size_t sampleCount = 0;
  SimulateResult result;
  if (restartTime < info.endTime - 1e-9) {
    std::cerr << "simulate: " << caseDir.string() << " from t = " << restartTime << " to "
              << info.endTime << " (" << info.cells << " cells, deltaT " << info.deltaT << ")"
              << (options.live ? ", agent moves sent live" : "") << std::endl;
    ProgressReporter progress(caseDir, options.label, restartTime, info.endTime);
    if (options.live) {
      runLive(caseDir, options, config, progress, sampleCount);
    } else {
      runToEnd(caseDir, options, info, restartTime, progress, sampleCount);
    }
    result.simulatedTime = info.endTime - restartTime;
  }

  // Every run's samples, merged: a restart's samples replace the killed run's after its start.
  const MergedSamples merged =
      readMergedSamples((caseDir / "postProcessing" / options.run.sampleFunction).string());
  requireNoSampleGaps(merged, caseDir.string());

  result.dataFile = options.output.empty() ? caseDir / "samples.h5" : fs::path(options.output);
  nlohmann::json manifest =
      makeManifest(description.at("config"), config.obstacle.seed, options.commandLine);
  manifest["case"] = fs::absolute(caseDir).string();
  manifest["derived"] = description.at("derived");
  writeDataSet(result.dataFile.string(), merged.samples, manifest);
  writeJsonAtomically(result.dataFile.string() + ".manifest.json", manifest);
  result.samples = merged.samples.size();
  result.wallSeconds = std::chrono::duration<double>(Clock::now() - start).count();
  std::cerr << "simulate: wrote " << result.dataFile.string() << " (" << result.samples
            << " samples, t " << (merged.samples.empty() ? 0.0 : merged.samples.front().time)
            << " .. " << (merged.samples.empty() ? 0.0 : merged.samples.back().time) << ")"
            << std::endl;
  return result;
}

}  // namespace perceptfoam
