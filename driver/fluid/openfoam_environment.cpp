#include "driver/fluid/openfoam_environment.hpp"

#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "driver/core/file_util.hpp"
#include "driver/core/numbers.hpp"
#include "driver/fluid/trajectory.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

std::string commandFilePath(const fs::path& caseDir) {
  return (caseDir / "commands" / "agent.txt").string();
}
fs::path stopFilePath(const fs::path& caseDir) { return caseDir / "commands" / "stop.txt"; }

// The pause between two looks at the samples while an action runs. A look lists the samples
// folder (a start folder per solver run, ~100 by the end of a campaign run) and opens the newest
// file: every 2 ms that cost each driver a quarter of a core, taken from the solvers beside it
// (2 drivers and 2 solvers on 2 cores). The solver waits for the next
// command after an action's last sample, so the pause only delays that command: <= 50 ms an
// action, against the tens of wall seconds an action takes. The samples read are the same.
constexpr std::chrono::milliseconds kSamplePollPause{50};

double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Runs a shell command line in the case with its runtime environment (caseEnvironment), waits.
void runInCase(const fs::path& caseDir, const std::string& commandLine,
               const std::string& logName) {
  const fs::path log = caseDir / logName;
  ChildProcess process =
      ChildProcess::start({"/bin/sh", "-c", ". ./caseEnvironment && " + commandLine},
                          caseDir.string(), {}, log.string());
  const ProcessStatus status = *process.waitFor(-1);
  if (!status.succeeded()) {
    throw SolverError(caseDir.string() + ": '" + commandLine + "' " + status.describe() +
                      "; last lines of " + log.string() + ":\n" + tailOfFile(log.string(), 25));
  }
}

}  // namespace

CaseInfo readCaseInfo(const fs::path& caseDir) {
  const fs::path file = caseDir / "perceptfoam.json";
  std::ifstream in(file);
  if (!in) {
    throw std::runtime_error(file.string() +
                             ": not found; is this a case folder written by `driver gen-case`?");
  }
  const nlohmann::json description = nlohmann::json::parse(in);
  CaseInfo info;
  const nlohmann::json& config = description.at("config");
  info.sampleInterval = config.at("sampleInterval").get<double>();
  info.endTime = config.at("endTime").get<double>();
  info.nTaps = config.at("nTaps").get<int>();
  info.agentWaitsForCommands = config.at("agent").at("waitForCommands").get<bool>();
  info.agentY0 = config.at("agent").at("y0").get<double>();
  info.deltaT = description.at("derived").at("deltaT").get<double>();
  info.cells = description.at("derived").at("cells").get<long>();
  return info;
}

std::vector<TimeFolder> timeFolders(const fs::path& dir) {
  std::vector<TimeFolder> out;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    if (!entry.is_directory()) continue;
    const std::optional<double> t = parseDouble(entry.path().filename().string());
    if (t && std::isfinite(*t)) out.push_back({*t, entry.path()});
  }
  return out;
}

double latestWrittenTime(const fs::path& caseDir) {
  // A time folder is a number-named folder holding the fields (0 holds the initial ones).
  double latest = 0.0;
  for (const TimeFolder& folder : timeFolders(caseDir))
    if (fs::exists(folder.path / "U") && folder.time > latest) latest = folder.time;
  return latest;
}

void removeSamplesFrom(const fs::path& caseDir, const std::string& sampleFunction, double time) {
  const fs::path samplesDir = caseDir / "postProcessing" / sampleFunction;
  if (!fs::is_directory(samplesDir)) return;
  for (const TimeFolder& folder : timeFolders(samplesDir))
    if (folder.time > time - kTimeTolerance) fs::remove_all(folder.path);
}

std::optional<std::string> divergenceIn(const Sample& sample) {
  auto bad = [](double v, double limit) { return !std::isfinite(v) || std::abs(v) > limit; };
  const std::string at = " at t = " + formatNumber(sample.time);
  if (bad(sample.agentCd, 100)) return "agent Cd = " + formatNumber(sample.agentCd) + at;
  if (bad(sample.agentCl, 100)) return "agent Cl = " + formatNumber(sample.agentCl) + at;
  // A single-cylinder case has no obstacle: its columns are NaN. A blow-up shows in the agent's
  // columns and taps as well, so only finite obstacle values are checked.
  auto huge = [](double v) { return std::isfinite(v) && std::abs(v) > 100; };
  if (huge(sample.obstacleCd)) return "obstacle Cd = " + formatNumber(sample.obstacleCd) + at;
  if (huge(sample.obstacleCl)) return "obstacle Cl = " + formatNumber(sample.obstacleCl) + at;
  for (size_t i = 0; i < sample.p.size(); ++i)
    if (bad(sample.p[i], 1000))
      return "tap " + std::to_string(i) + " pressure = " + formatNumber(sample.p[i]) + at;
  return std::nullopt;
}

std::optional<std::string> floatingPointExceptionIn(const fs::path& solverLog) {
  const std::string tail = tailOfFile(solverLog.string(), 60);
  // The trap's own stack trace (Foam::sigFpe::sigHandler) or the shell's "Floating point
  // exception". Not the banner's "trapFpe: Floating point exception trapping enabled": a solver
  // stopped (killed, cancelled) soon after starting still has it in its last lines.
  std::istringstream lines(tail);
  for (std::string line; std::getline(lines, line);) {
    if (line.find("sigFpe::sigHandler") != std::string::npos) return tail;
    if (line.find("Floating point exception") != std::string::npos &&
        line.find("trapping") == std::string::npos)
      return tail;
  }
  return std::nullopt;
}

std::optional<std::string> samplerLoadFailure(const fs::path& solverLog) {
  const std::string tail = tailOfFile(solverLog.string(), 80);
  if (tail.find("while loading function object") == std::string::npos) return std::nullopt;
  return tail;
}

void meshCase(const fs::path& caseDir) {
  if (fs::exists(caseDir / "constant" / "polyMesh" / "owner")) return;
  runInCase(caseDir, "./Allrun mesh", "log.Allrun.mesh");
}

JobSpec solverJobSpec(const fs::path& caseDir, const SolverRunOptions& options) {
  return {caseDir, ". ./caseEnvironment && exec overPimpleDyMFoam", caseDir / options.logName,
          caseDir.filename().string()};
}

std::unique_ptr<SolverJob> startSolver(const fs::path& caseDir, const SolverRunOptions& options) {
  return makeExecutor(options.executor)->start(solverJobSpec(caseDir, options));
}

OpenFoamEnvironment::OpenFoamEnvironment(fs::path caseDir, SolverRunOptions options)
    : caseDir_(std::move(caseDir)), options_(std::move(options)), info_(readCaseInfo(caseDir_)) {
  if (!info_.agentWaitsForCommands) {
    throw std::runtime_error(caseDir_.string() +
                             ": the case was not generated for coupling; set agent.waitForCommands "
                             "true in its config so the solver waits for each command");
  }
}

OpenFoamEnvironment::~OpenFoamEnvironment() { close(); }

std::vector<Sample> OpenFoamEnvironment::reset() {
  close();
  meshCase(caseDir_);
  commands_ = std::make_unique<CommandFileWriter>(commandFilePath(caseDir_));
  // A stop request left by a killed run would end this one early at a time it never asked for.
  fs::remove(stopFilePath(caseDir_));

  // A resumed case continues from its last written time; moves already in the command file
  // beyond it are replayed by the solver, so the environment's time is the commanded horizon.
  const double restartTime = latestWrittenTime(caseDir_);
  removeSamplesFrom(caseDir_, options_.sampleFunction, restartTime);
  time_ = restartTime;
  agentY_ = info_.agentY0;
  if (const std::optional<MoveCommand>& last = commands_->lastCommand()) {
    agentY_ = last->yTarget;
    time_ = std::max(time_, last->tEnd);
  }
  startSolverHere();
  if (time_ > restartTime) return waitForSamples(time_);
  return {};
}

void OpenFoamEnvironment::restoreState(double time) {
  close();
  meshCase(caseDir_);
  // Everything after the saved state goes: later time folders, the samples of solver runs that
  // started at or after it (the restarted solver writes them again), later commands.
  for (const TimeFolder& folder : timeFolders(caseDir_))
    if (folder.time > time + kTimeTolerance) fs::remove_all(folder.path);
  const double written = latestWrittenTime(caseDir_);
  if (std::abs(written - time) > kTimeTolerance) {
    throw SolverError(caseDir_.string() + ": no saved state at t = " + formatNumber(time) +
                      " (the latest time folder is " + formatNumber(written) + ")");
  }
  removeSamplesFrom(caseDir_, options_.sampleFunction, time);
  const std::string commandFile = commandFilePath(caseDir_);
  if (fs::exists(commandFile)) truncateCommandFile(commandFile, time);
  fs::remove(stopFilePath(caseDir_));
  commands_ = std::make_unique<CommandFileWriter>(commandFile);

  time_ = time;
  agentY_ = info_.agentY0;
  if (const std::optional<MoveCommand>& last = commands_->lastCommand()) agentY_ = last->yTarget;
  startSolverHere();
}

void OpenFoamEnvironment::startSolverHere() {
  // Samples already on disk (earlier runs) are not this run's: skip them. The tail also skips
  // the restarted solver's recomputation of any of them.
  tail_ = std::make_unique<SampleTail>(
      (caseDir_ / "postProcessing" / options_.sampleFunction).string());
  tail_->poll();
  solver_ = startSolver(caseDir_, options_);
  ++solverStarts_;
}

std::vector<Sample> OpenFoamEnvironment::step(const AgentMove& move) {
  if (!commands_) throw std::logic_error("OpenFoamEnvironment::step before reset()");
  // The solver stopped after the last saved state; it continues from the fields it wrote.
  if (!solver_) startSolverHere();
  const double interval = info_.sampleInterval;
  const long steps = std::max(1L, std::lround(std::ceil(move.duration / interval - 1e-9)));
  const MoveCommand command{time_, quantizeTime(time_ + steps * interval, interval), move.yTarget};
  // The stop request must be on disk before the command that lets the solver reach its time.
  if (move.saveStateAfter)
    writeFileAtomically(stopFilePath(caseDir_), formatNumber(command.tEnd) + "\n");
  commands_->append(command);
  std::vector<Sample> samples = waitForSamples(command.tEnd);
  time_ = command.tEnd;
  agentY_ = move.yTarget;
  if (move.saveStateAfter) finishSavedState(command.tEnd);
  return samples;
}

void OpenFoamEnvironment::finishSavedState(double time) {
  const fs::path log = caseDir_ / options_.logName;
  const std::optional<ProcessStatus> status = solver_->waitFor(options_.stallTimeout);
  if (!status) {
    solver_->terminate();
    solver_.reset();
    throw SolverError("solver in " + caseDir_.string() +
                      " did not stop after writing t = " + formatNumber(time) + " within " +
                      formatNumber(options_.stallTimeout) + " wall seconds; last lines of " +
                      log.string() + ":\n" + tailOfFile(log.string(), 30));
  }
  solver_.reset();
  if (!status->succeeded()) {
    throw SolverError("solver in " + caseDir_.string() + " " + status->describe() +
                      " while writing the state at t = " + formatNumber(time) + "; last lines of " +
                      log.string() + ":\n" + tailOfFile(log.string(), 30));
  }
  const double written = latestWrittenTime(caseDir_);
  if (std::abs(written - time) > kTimeTolerance) {
    throw SolverError("solver in " + caseDir_.string() + " stopped without writing t = " +
                      formatNumber(time) + " (latest time folder " + formatNumber(written) +
                      "); is the writeAndStop function object in system/controlDict?");
  }
  fs::remove(stopFilePath(caseDir_));
  savedStates_.push_back(time);
  while (savedStates_.size() > static_cast<size_t>(keptSavedStates_) + 1) {
    const double old = savedStates_.front();
    savedStates_.erase(savedStates_.begin());
    for (const TimeFolder& folder : timeFolders(caseDir_))
      if (folder.time > 0 && std::abs(folder.time - old) < kTimeTolerance)
        fs::remove_all(folder.path);
  }
}

std::vector<Sample> OpenFoamEnvironment::waitForSamples(double untilTime) {
  const Clock::time_point start = Clock::now();
  Clock::time_point lastProgress = start, lastCheck = start;
  const long untilIndex = std::lround(untilTime / info_.sampleInterval);
  std::vector<Sample> samples;
  while (true) {
    std::vector<Sample> fresh = tail_->poll();
    if (!fresh.empty()) lastProgress = Clock::now();
    for (Sample& sample : fresh) {
      if (const std::optional<std::string> blowUp = divergenceIn(sample)) {
        close();
        throw SolverDiverged("the flow in " + caseDir_.string() + " diverged: " + *blowUp +
                             "; a smaller time step (maxCourant, deltaT) is the usual cure");
      }
      samples.push_back(std::move(sample));
    }
    if (tail_->lastIndex() && *tail_->lastIndex() >= untilIndex) break;
    if (!tail_->lastIndex() && secondsSince(lastCheck) > 0.5) {
      lastCheck = Clock::now();
      if (const std::optional<std::string> failure =
              samplerLoadFailure(caseDir_ / options_.logName)) {
        close();
        throw SolverError("the pressureTaps function object of " + caseDir_.string() +
                          " did not load, so the run would sample nothing; solver log:\n" +
                          *failure);
      }
    }
    const ProcessStatus status = solver_->poll();
    // A job still waiting in a cluster's queue is not hung: its stall time starts at its start.
    if (status.running() && !solver_->started()) lastProgress = Clock::now();
    if (!status.running()) {
      // It may have written the last samples just before it stopped (a saved state).
      for (Sample& sample : tail_->poll()) samples.push_back(std::move(sample));
      if (tail_->lastIndex() && *tail_->lastIndex() >= untilIndex) break;
      const fs::path log = caseDir_ / options_.logName;
      solver_.reset();
      if (const std::optional<std::string> fpe = floatingPointExceptionIn(log))
        throw SolverDiverged("the flow in " + caseDir_.string() +
                             " diverged: the solver stopped on a floating-point exception before "
                             "t = " +
                             formatNumber(untilTime) +
                             "; a smaller time step (maxCourant, deltaT) is the usual cure; "
                             "last lines of " +
                             log.string() + ":\n" + *fpe);
      throw SolverError("solver in " + caseDir_.string() + " " + status.describe() +
                        " before t = " + formatNumber(untilTime) + "; last lines of " +
                        log.string() + ":\n" + tailOfFile(log.string(), 30));
    }
    if (secondsSince(lastProgress) > options_.stallTimeout) {
      solver_->terminate();
      solver_.reset();
      const fs::path log = caseDir_ / options_.logName;
      throw SolverError("solver in " + caseDir_.string() + " produced no sample for " +
                        formatNumber(options_.stallTimeout) +
                        " wall seconds (hung?) and was stopped; last lines of " + log.string() +
                        ":\n" + tailOfFile(log.string(), 30));
    }
    std::this_thread::sleep_for(kSamplePollPause);
  }
  return samples;
}

void OpenFoamEnvironment::close() {
  if (solver_) {
    solver_->terminate();
    solver_.reset();
  }
}

}  // namespace perceptfoam
