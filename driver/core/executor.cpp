#include "driver/core/executor.hpp"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "driver/core/file_util.hpp"
#include "driver/core/numbers.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Configuration

const ConfigSchema<ExecutorConfig>& executorConfigSchema() {
  static const ConfigSchema<ExecutorConfig> schema = [] {
    ConfigSchema<ExecutorConfig> s("executor section");
    s.choice(
         "kind", {"local", "slurm"}, "local processes, or one SLURM job per solver",
         [](auto& c) -> auto& { return c.kind; })
        .text(
            "partition", "sbatch --partition (empty: the cluster's default)",
            [](auto& c) -> auto& { return c.partition; })
        .text(
            "timeLimit", "sbatch --time, e.g. \"02:00:00\" (empty: the partition's default)",
            [](auto& c) -> auto& { return c.timeLimit; })
        .integer(
            "coresPerJob", {1, 1024},
            "sbatch --cpus-per-task (one serial solver per core pays at 10k cells)",
            [](auto& c) -> auto& { return c.coresPerJob; })
        .textList(
            "sbatchArgs", "further sbatch arguments, e.g. \"--account=cfd\"",
            [](auto& c) -> auto& { return c.sbatchArgs; })
        .number(
            "pollInterval", {0.05, 600}, "wall seconds between squeue checks",
            [](auto& c) -> auto& { return c.pollInterval; })
        .number(
            "queueTimeout", {0, 1e7},
            "wall seconds a job may wait in the queue before it is cancelled and counts as "
            "failed (0: wait for ever)",
            [](auto& c) -> auto& { return c.queueTimeout; })
        .integer(
            "maxParallel", {0, 10000}, "job arrays: at most this many tasks at once (0: no limit)",
            [](auto& c) -> auto& { return c.maxParallel; });
    return s;
  }();
  return schema;
}

ExecutorConfig parseExecutorConfig(const json& j, const std::string& source) {
  return executorConfigSchema().parse(j, source);
}

json toJson(const ExecutorConfig& c) { return executorConfigSchema().toJson(c); }

ExecutorConfig executorFromOption(const std::string& option) {
  ExecutorConfig c;
  if (option.empty() || option == "local") return c;
  if (option == "slurm") {
    c.kind = "slurm";
    return c;
  }
  if (!fs::exists(option))
    throw ConfigError("--executor '" + option +
                      "' is neither local, slurm nor an existing JSON file of an executor section");
  return executorConfigSchema().load(option);
}

std::optional<ProcessStatus> SolverJob::waitFor(double timeoutSeconds) {
  const Clock::time_point start = Clock::now();
  auto pause = std::chrono::milliseconds(1);
  while (true) {
    ProcessStatus status = poll();
    if (!status.running()) return status;
    if (timeoutSeconds >= 0 && secondsSince(start) >= timeoutSeconds) return std::nullopt;
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::milliseconds(50));
  }
}

std::vector<std::unique_ptr<SolverJob>> Executor::startAll(const std::vector<JobSpec>& specs) {
  std::vector<std::unique_ptr<SolverJob>> jobs;
  for (const JobSpec& s : specs) jobs.push_back(start(s));
  return jobs;
}

// ---------------------------------------------------------------------------------------------
// local: a child process

namespace {

class LocalJob : public SolverJob {
 public:
  explicit LocalJob(const JobSpec& spec)
      : child_(ChildProcess::start({"/bin/sh", "-c", spec.commandLine}, spec.workingDir.string(),
                                   {}, spec.logPath.string())) {}
  ProcessStatus poll() override { return child_.poll(); }
  bool started() override { return true; }
  ProcessStatus terminate(double graceSeconds) override { return child_.terminate(graceSeconds); }
  std::string describe() const override { return "pid " + std::to_string(child_.pid()); }
  int pid() const override { return child_.pid(); }

 private:
  ChildProcess child_;
};

class LocalExecutor : public Executor {
 public:
  std::unique_ptr<SolverJob> start(const JobSpec& spec) override {
    return std::make_unique<LocalJob>(spec);
  }
};

// ---------------------------------------------------------------------------------------------
// slurm: sbatch, state files, squeue as the fallback, scancel

std::string shellQuote(const std::string& s) {
  std::string out = "'";
  for (char ch : s) out += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return out + "'";
}

struct CommandResult {
  ProcessStatus status;
  std::string output;
};

// Runs a SLURM client command and returns its status and output (stdout and stderr together).
CommandResult runClient(const std::vector<std::string>& argv, double timeoutSeconds = 30) {
  char pattern[] = "/tmp/perceptfoam_slurm_XXXXXX";
  const int fd = ::mkstemp(pattern);
  if (fd < 0) throw ProcessError("cannot create a temporary file for " + argv.front());
  ::close(fd);
  CommandResult result;
  try {
    ChildProcess child = ChildProcess::start(argv, "", {}, pattern);
    std::optional<ProcessStatus> status = child.waitFor(timeoutSeconds);
    result.status = status ? *status : child.terminate(1.0);
    if (!status) result.status.note = "no answer within " + formatNumber(timeoutSeconds) + " s";
    result.output = readWholeFile(pattern);
  } catch (...) {
    ::unlink(pattern);
    throw;
  }
  ::unlink(pattern);
  return result;
}

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r\n") - a + 1);
}

// Where one submitted run keeps its state: <workingDir>/.slurm/<tag>.{started,rc,out}.
struct SlurmTask {
  JobSpec spec;
  fs::path state;  // the path prefix
};

class SlurmJob : public SolverJob {
 public:
  SlurmJob(std::string id, SlurmTask task, const ExecutorConfig& config)
      : id_(std::move(id)), task_(std::move(task)), config_(config), submitted_(Clock::now()) {}
  ~SlurmJob() override {
    try {
      if (!final_) terminate(2.0);
    } catch (...) {
      // a destructor must not throw; the job's own time limit ends it
    }
  }

  ProcessStatus poll() override {
    if (final_) return *final_;
    if (const std::optional<ProcessStatus> s = readExitStatus()) return *(final_ = s);
    if (!startedSeen_ && config_.queueTimeout > 0 && !started() &&
        secondsSince(submitted_) > config_.queueTimeout) {
      runClient({"scancel", id_});
      ProcessStatus s;
      s.state = ProcessStatus::State::Killed;
      s.note = "SLURM job " + id_ + " waited in the queue longer than queueTimeout = " +
               formatNumber(config_.queueTimeout) + " s and was cancelled";
      return *(final_ = s);
    }
    if (secondsSince(lastQuery_) < config_.pollInterval) return running();
    lastQuery_ = Clock::now();
    // The job script writes its exit status as its last act; a job that is gone without it was
    // cancelled (scancel past KillWait), timed out, or lost its node.
    const CommandResult q = runClient({"squeue", "-h", "-j", id_, "-o", "%T"}, 30);
    if (!q.status.succeeded() && q.output.find("Invalid job id") == std::string::npos)
      return running();  // the controller did not answer: no conclusion (the stall timer runs)
    const std::string state = trim(q.output);
    const bool alive = state == "PENDING" || state == "RUNNING" || state == "CONFIGURING" ||
                       state == "COMPLETING" || state == "SUSPENDED" || state == "REQUEUED" ||
                       state == "RESIZING";
    if (alive) {
      goneCount_ = 0;
      return running();
    }
    // Gone (or ending): give the exit-status file a moment to appear over a shared file system.
    if (++goneCount_ < 3) return running();
    if (const std::optional<ProcessStatus> s = readExitStatus()) return *(final_ = s);
    ProcessStatus s;
    s.state = ProcessStatus::State::Killed;
    s.note = "SLURM job " + id_ + " ended without an exit status" +
             (state.empty() ? std::string(" (no longer in squeue)") : " (squeue: " + state + ")");
    return *(final_ = s);
  }

  bool started() override {
    if (!startedSeen_) startedSeen_ = fs::exists(statePath(".started"));
    return startedSeen_;
  }

  ProcessStatus terminate(double graceSeconds) override {
    if (final_) return *final_;
    runClient({"scancel", id_});
    // scancel sends SIGTERM; the job script passes it to the solver and writes its status.
    const Clock::time_point start = Clock::now();
    auto cancelled = [this](ProcessStatus s) {
      s.note = "SLURM job " + id_ + " cancelled by the driver";
      return *(final_ = s);
    };
    while (secondsSince(start) < graceSeconds + 30) {
      if (const std::optional<ProcessStatus> s = readExitStatus()) return cancelled(*s);
      const CommandResult q = runClient({"squeue", "-h", "-j", id_, "-o", "%T"}, 30);
      if (q.status.succeeded() && trim(q.output).empty()) break;
      if (secondsSince(start) > graceSeconds) runClient({"scancel", "--signal=KILL", id_});
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    if (const std::optional<ProcessStatus> s = readExitStatus()) return cancelled(*s);
    ProcessStatus s;
    s.state = ProcessStatus::State::Killed;
    s.code = SIGTERM;
    return cancelled(s);
  }

  std::string describe() const override { return "SLURM job " + id_; }

 private:
  static ProcessStatus running() { return {}; }
  fs::path statePath(const std::string& suffix) const {
    return fs::path(task_.state.string() + suffix);
  }
  // "<code>" written by the job script: the solver's exit code, 128 + n for signal n.
  std::optional<ProcessStatus> readExitStatus() const {
    std::ifstream in(statePath(".rc"));
    int code = 0;
    if (!(in >> code)) return std::nullopt;
    ProcessStatus s;
    if (code > 128) {
      s.state = ProcessStatus::State::Killed;
      s.code = code - 128;
    } else {
      s.state = ProcessStatus::State::Exited;
      s.code = code;
    }
    std::string word;
    if (in >> word && word == "cancelled") s.note = "SLURM job " + id_ + " cancelled";
    return s;
  }

  std::string id_;
  SlurmTask task_;
  ExecutorConfig config_;
  Clock::time_point submitted_;
  Clock::time_point lastQuery_{};
  bool startedSeen_ = false;
  int goneCount_ = 0;
  std::optional<ProcessStatus> final_;
};

class SlurmExecutor : public Executor {
 public:
  explicit SlurmExecutor(ExecutorConfig config) : config_(std::move(config)) {}

  std::unique_ptr<SolverJob> start(const JobSpec& spec) override {
    return std::move(startAll({spec}).front());
  }

  // One sbatch for all specs: a job array when there are several (task i runs spec i).
  std::vector<std::unique_ptr<SolverJob>> startAll(const std::vector<JobSpec>& specs) override {
    if (specs.empty()) return {};
    static std::atomic<long> counter{0};
    const std::string tag = std::to_string(::getpid()) + "-" + std::to_string(counter++) + "-" +
                            std::to_string(std::chrono::system_clock::now().time_since_epoch() /
                                           std::chrono::milliseconds(1));
    std::vector<SlurmTask> tasks;
    for (const JobSpec& s : specs) {
      const fs::path dir = fs::absolute(s.workingDir) / ".slurm";
      fs::create_directories(dir);
      tasks.push_back({s, dir / ("job-" + tag)});
    }
    const fs::path script = fs::path(tasks.front().state.string() + ".sh");
    writeFileAtomically(script.string(), jobScript(tasks));

    std::vector<std::string> argv = {"sbatch",
                                     "--parsable",
                                     "--job-name=pf-" + specs.front().name,
                                     "--ntasks=1",
                                     "--cpus-per-task=" + std::to_string(config_.coresPerJob),
                                     "--output=" + tasks.front().state.string() + "-%a.out"};
    if (specs.size() > 1) {
      std::string array = "--array=0-" + std::to_string(specs.size() - 1);
      if (config_.maxParallel > 0) array += "%" + std::to_string(config_.maxParallel);
      argv.push_back(array);
    }
    if (!config_.partition.empty()) argv.push_back("--partition=" + config_.partition);
    if (!config_.timeLimit.empty()) argv.push_back("--time=" + config_.timeLimit);
    for (const std::string& a : config_.sbatchArgs) argv.push_back(a);
    argv.push_back(script.string());
    const CommandResult r = runClient(argv, 60);
    const std::string out = trim(r.output);
    const std::string id = out.substr(0, out.find(';'));
    if (!r.status.succeeded() || id.empty() || id.find_first_not_of("0123456789") != id.npos) {
      throw ProcessError("sbatch " + script.string() + " " + r.status.describe() + ": " + out +
                         " (is SLURM running here? `sinfo` should list a node)");
    }
    std::vector<std::unique_ptr<SolverJob>> jobs;
    for (size_t i = 0; i < tasks.size(); ++i) {
      const std::string taskId = specs.size() > 1 ? id + "_" + std::to_string(i) : id;
      jobs.push_back(std::make_unique<SlurmJob>(taskId, tasks[i], config_));
    }
    return jobs;
  }

 private:
  // The batch script. It records when it starts and, as its last act, the solver's exit status
  // (128 + n for a signal); scancel's SIGTERM is passed on to the solver and marked "cancelled".
  static std::string jobScript(const std::vector<SlurmTask>& tasks) {
    std::ostringstream s;
    s << "#!/bin/sh\n"
         "# Written by the PerceptFoam driver (slurm executor); one task per case run.\n"
         "case \"${SLURM_ARRAY_TASK_ID:-0}\" in\n";
    for (size_t i = 0; i < tasks.size(); ++i) {
      const SlurmTask& t = tasks[i];
      s << "  " << i << ") dir=" << shellQuote(fs::absolute(t.spec.workingDir).string())
        << "; state=" << shellQuote(t.state.string())
        << "; log=" << shellQuote(fs::absolute(t.spec.logPath).string())
        << "; command=" << shellQuote(t.spec.commandLine) << " ;;\n";
    }
    s << "  *) echo \"no task $SLURM_ARRAY_TASK_ID\" >&2; exit 2 ;;\n"
         "esac\n"
         "echo \"${SLURM_JOB_ID:-?} $(hostname)\" > \"$state.started.tmp\" && "
         "mv \"$state.started.tmp\" \"$state.started\"\n"
         "cd \"$dir\" || { echo 127 > \"$state.rc\"; exit 127; }\n"
         "cancelled=\n"
         "trap 'cancelled=cancelled; kill -TERM $child 2>/dev/null' TERM INT\n"
         "/bin/sh -c \"$command\" >> \"$log\" 2>&1 &\n"
         "child=$!\n"
         "while :; do wait $child; rc=$?; kill -0 $child 2>/dev/null || break; done\n"
         "echo \"$rc $cancelled\" > \"$state.rc.tmp\" && mv \"$state.rc.tmp\" \"$state.rc\"\n"
         "exit $rc\n";
    return s.str();
  }

  ExecutorConfig config_;
};

}  // namespace

std::unique_ptr<Executor> makeExecutor(const ExecutorConfig& config) {
  if (config.kind == "slurm") return std::make_unique<SlurmExecutor>(config);
  if (config.kind == "local") return std::make_unique<LocalExecutor>();
  throw ConfigError("executor kind '" + config.kind + "' is not one of: local, slurm");
}

}  // namespace perceptfoam
