// Child processes for the solver (and helpers such as blockMesh), started without a shell.
//
// Each child runs in its own process group, so stopping it also stops whatever it started (the
// solver may be an `mpirun` tree). Its stdout and stderr go to a log file, whose tail is what
// error reports show (tailOfFile). Nothing here knows about OpenFOAM.
#pragma once

#include <sys/types.h>

#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace perceptfoam {

class ProcessError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ProcessStatus {
  enum class State { Running, Exited, Killed };
  State state = State::Running;
  int code = 0;      // exit code (Exited) or signal number (Killed; 0: unknown)
  std::string note;  // what else is known, e.g. "SLURM job 12 ended as CANCELLED"

  bool running() const { return state == State::Running; }
  bool succeeded() const { return state == State::Exited && code == 0; }
  // "running", "exited with code 3", "killed by signal 9 (Killed)".
  std::string describe() const;
};

class ChildProcess {
 public:
  // Starts argv[0] (looked up in PATH when it has no '/') with the arguments argv[1..], in
  // `workingDir` (empty: the current one), with the current environment plus `extraEnv`
  // (overriding), stdin from /dev/null, stdout+stderr appended to `logPath` (created; empty:
  // /dev/null). Throws ProcessError when the log cannot be opened or the program cannot be
  // executed (e.g. "cannot run 'overPimpleDyMFoam': No such file or directory").
  static ChildProcess start(const std::vector<std::string>& argv, const std::string& workingDir,
                            const std::map<std::string, std::string>& extraEnv,
                            const std::string& logPath);

  ChildProcess() = default;
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  ChildProcess(ChildProcess&& other) noexcept;
  ChildProcess& operator=(ChildProcess&& other) noexcept;
  // A child still running is stopped with terminate(2 s grace).
  ~ChildProcess();

  // Non-blocking. Once the child has ended, the status stays the same on later calls. When the
  // group leader ends, any processes left in its group (e.g. MPI ranks of a killed mpirun) are
  // killed with SIGKILL before the leader is reaped.
  ProcessStatus poll();

  // Waits up to timeoutSeconds (< 0: for ever); nullopt if it is still running then.
  std::optional<ProcessStatus> waitFor(double timeoutSeconds);

  // SIGTERM (plus SIGCONT, so a stopped child can act on it) to the whole group, then SIGKILL
  // after `graceSeconds` if the child has not ended. Returns the final status.
  ProcessStatus terminate(double graceSeconds = 5.0);

  // Sends a signal to the whole process group (e.g. SIGSTOP/SIGCONT in fault tests).
  void signalGroup(int signal);

  pid_t pid() const { return pid_; }
  bool started() const { return pid_ > 0; }
  const std::string& logPath() const { return logPath_; }
  const std::vector<std::string>& argv() const { return argv_; }

 private:
  pid_t pid_ = -1;
  std::optional<ProcessStatus> final_;
  std::string logPath_;
  std::vector<std::string> argv_;
};

// The last nLines lines of a text file ("" when it cannot be read), for error reports. Reads only
// the end of the file, so it is cheap on a long solver log.
std::string tailOfFile(const std::string& path, size_t nLines);

// Runs argv without a shell and returns what it printed (stdout and stderr together), or nullopt
// if it cannot be started, exits non-zero, or runs longer than timeoutSeconds. For short queries
// such as `git rev-parse HEAD` or `dpkg-query`, which print nothing on stderr when they succeed.
std::optional<std::string> captureOutput(const std::vector<std::string>& argv,
                                         double timeoutSeconds = 10.0);

}  // namespace perceptfoam
