#include "driver/core/process.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <thread>

#include "driver/core/file_util.hpp"

extern char** environ;

namespace perceptfoam {
namespace {

using Clock = std::chrono::steady_clock;

// What the child reports through the close-on-exec pipe when exec (or a step before it) fails.
struct ExecFailure {
  int step;  // 0 = chdir, 1 = exec
  int error;
};

ProcessStatus statusFromWait(int waitStatus) {
  ProcessStatus status;
  if (WIFEXITED(waitStatus)) {
    status.state = ProcessStatus::State::Exited;
    status.code = WEXITSTATUS(waitStatus);
  } else {
    status.state = ProcessStatus::State::Killed;
    status.code = WTERMSIG(waitStatus);
  }
  return status;
}

std::string joinArgs(const std::vector<std::string>& argv) {
  std::string text;
  for (const std::string& arg : argv) text += (text.empty() ? "" : " ") + arg;
  return text;
}

}  // namespace

std::string ProcessStatus::describe() const {
  std::string text;
  switch (state) {
    case State::Running:
      text = "running";
      break;
    case State::Exited:
      text = "exited with code " + std::to_string(code);
      break;
    case State::Killed:
      text = code > 0 ? "killed by signal " + std::to_string(code) + " (" + strsignal(code) + ")"
                      : "killed";
      break;
  }
  return note.empty() ? text : text + " (" + note + ")";
}

ChildProcess ChildProcess::start(const std::vector<std::string>& argv,
                                 const std::string& workingDir,
                                 const std::map<std::string, std::string>& extraEnv,
                                 const std::string& logPath) {
  if (argv.empty() || argv[0].empty()) throw ProcessError("ChildProcess::start: empty argv");
  const std::string logTarget = logPath.empty() ? "/dev/null" : logPath;
  int logFd = ::open(logTarget.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (logFd < 0) {
    throw ProcessError(logTarget + ": cannot open log file (" + systemErrorText(errno) + ")");
  }

  // Everything the child needs is built before fork(): between fork and exec only
  // async-signal-safe calls are allowed (the driver has threads).
  std::vector<char*> args;
  for (const std::string& arg : argv) args.push_back(const_cast<char*>(arg.c_str()));
  args.push_back(nullptr);
  std::map<std::string, std::string> environment;
  for (char** entry = environ; *entry != nullptr; ++entry) {
    std::string text = *entry;
    auto equals = text.find('=');
    if (equals != std::string::npos) environment[text.substr(0, equals)] = text.substr(equals + 1);
  }
  for (const auto& [key, value] : extraEnv) environment[key] = value;
  std::vector<std::string> envStrings;
  for (const auto& [key, value] : environment) envStrings.push_back(key + "=" + value);
  std::vector<char*> envp;
  for (std::string& entry : envStrings) envp.push_back(entry.data());
  envp.push_back(nullptr);

  int reportPipe[2];
  if (::pipe2(reportPipe, O_CLOEXEC) != 0) {
    int error = errno;
    ::close(logFd);
    throw ProcessError("cannot create a pipe (" + systemErrorText(error) + ")");
  }

  const pid_t parent = ::getpid();
  pid_t pid = ::fork();
  if (pid < 0) {
    int error = errno;
    ::close(logFd);
    ::close(reportPipe[0]);
    ::close(reportPipe[1]);
    throw ProcessError("cannot fork to run '" + argv[0] + "' (" + systemErrorText(error) + ")");
  }
  if (pid == 0) {
    ::setpgid(0, 0);
    // A child never outlives the driver: if the driver is killed (even by SIGKILL), the kernel
    // kills the child, so a resumed run never meets an orphan solver writing into the same case.
    // (The setting survives exec; the solver itself runs in this same process.)
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);  // the driver died before prctl took effect
    // Default signal handling in the child, whatever the driver installed.
    ::signal(SIGINT, SIG_DFL);
    ::signal(SIGTERM, SIG_DFL);
    ::signal(SIGPIPE, SIG_DFL);
    int devNull = ::open("/dev/null", O_RDONLY);
    if (devNull >= 0) ::dup2(devNull, 0);
    ::dup2(logFd, 1);
    ::dup2(logFd, 2);
    ExecFailure failure{0, 0};
    if (!workingDir.empty() && ::chdir(workingDir.c_str()) != 0) {
      failure = {0, errno};
    } else {
      ::execvpe(args[0], args.data(), envp.data());
      failure = {1, errno};
    }
    ssize_t ignored = ::write(reportPipe[1], &failure, sizeof failure);
    (void)ignored;
    ::_exit(127);
  }
  ::setpgid(pid, pid);  // also in the parent, so the group exists before we ever signal it
  ::close(logFd);
  ::close(reportPipe[1]);
  ExecFailure failure{};
  ssize_t n;
  do {
    n = ::read(reportPipe[0], &failure, sizeof failure);
  } while (n < 0 && errno == EINTR);
  ::close(reportPipe[0]);
  if (n == ssize_t(sizeof failure)) {
    int ignored;
    ::waitpid(pid, &ignored, 0);
    if (failure.step == 0) {
      throw ProcessError("cannot run '" + joinArgs(argv) + "': cannot enter working folder " +
                         workingDir + " (" + systemErrorText(failure.error) + ")");
    }
    throw ProcessError("cannot run '" + argv[0] + "': " + systemErrorText(failure.error));
  }

  ChildProcess child;
  child.pid_ = pid;
  child.logPath_ = logPath;
  child.argv_ = argv;
  return child;
}

ChildProcess::ChildProcess(ChildProcess&& other) noexcept
    : pid_(other.pid_),
      final_(other.final_),
      logPath_(std::move(other.logPath_)),
      argv_(std::move(other.argv_)) {
  other.pid_ = -1;
  other.final_.reset();
}

ChildProcess& ChildProcess::operator=(ChildProcess&& other) noexcept {
  if (this != &other) {
    try {
      if (pid_ > 0 && !final_) terminate(2.0);
    } catch (const std::exception&) {
    }
    pid_ = other.pid_;
    final_ = other.final_;
    logPath_ = std::move(other.logPath_);
    argv_ = std::move(other.argv_);
    other.pid_ = -1;
    other.final_.reset();
  }
  return *this;
}

ChildProcess::~ChildProcess() {
  try {
    if (pid_ > 0 && !final_) terminate(2.0);
  } catch (const std::exception&) {
    // A destructor must not throw; the child is gone or unreachable either way.
  }
}

ProcessStatus ChildProcess::poll() {
  if (final_) return *final_;
  if (pid_ <= 0) throw ProcessError("ChildProcess::poll: no process was started");
  // Look without reaping first: while the leader is a zombie its group id cannot be reused, so
  // signalling the group afterwards is safe.
  siginfo_t info;
  std::memset(&info, 0, sizeof info);
  while (::waitid(P_PID, id_t(pid_), &info, WEXITED | WNOHANG | WNOWAIT) != 0) {
    if (errno != EINTR) throw ProcessError("waitid failed: " + systemErrorText(errno));
  }
  if (info.si_pid == 0) return ProcessStatus{};  // still running
  ::kill(-pid_, SIGKILL);                        // leftovers of the group, if any
  int waitStatus = 0;
  while (::waitpid(pid_, &waitStatus, 0) < 0) {
    if (errno != EINTR) throw ProcessError("waitpid failed: " + systemErrorText(errno));
  }
  final_ = statusFromWait(waitStatus);
  return *final_;
}

std::optional<ProcessStatus> ChildProcess::waitFor(double timeoutSeconds) {
  auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                     std::chrono::duration<double>(std::max(0.0, timeoutSeconds)));
  auto pause = std::chrono::milliseconds(1);
  while (true) {
    ProcessStatus status = poll();
    if (!status.running()) return status;
    if (timeoutSeconds >= 0 && Clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::milliseconds(50));
  }
}

ProcessStatus ChildProcess::terminate(double graceSeconds) {
  if (final_) return *final_;
  if (pid_ <= 0) throw ProcessError("ChildProcess::terminate: no process was started");
  ::kill(-pid_, SIGTERM);
  ::kill(-pid_, SIGCONT);
  if (auto status = waitFor(graceSeconds)) return *status;
  ::kill(-pid_, SIGKILL);
  return *waitFor(-1);
}

void ChildProcess::signalGroup(int signal) {
  if (pid_ > 0 && !final_) ::kill(-pid_, signal);
}

std::string tailOfFile(const std::string& path, size_t nLines) {
  std::ifstream in(path, std::ios::binary);
  if (!in || nLines == 0) return "";
  in.seekg(0, std::ios::end);
  std::streamoff size = in.tellg();
  // Read backwards in blocks until enough newlines are in hand.
  std::string tail;
  std::streamoff position = size;
  const std::streamoff block = 8192;
  while (position > 0) {
    std::streamoff start = std::max<std::streamoff>(0, position - block);
    std::string chunk(size_t(position - start), '\0');
    in.seekg(start);
    in.read(chunk.data(), std::streamsize(chunk.size()));
    tail = chunk + tail;
    position = start;
    // nLines lines need nLines newlines before them (plus one if the file ends with '\n').
    size_t needed = nLines + (tail.back() == '\n' ? 1 : 0);
    if (size_t(std::count(tail.begin(), tail.end(), '\n')) >= needed) break;
  }
  size_t end = tail.size();
  if (end > 0 && tail[end - 1] == '\n') --end;
  size_t begin = end;
  size_t lines = 0;
  while (begin > 0) {
    if (tail[begin - 1] == '\n' && ++lines == nLines) break;
    --begin;
  }
  return tail.substr(begin, end - begin);
}

std::optional<std::string> captureOutput(const std::vector<std::string>& argv,
                                         double timeoutSeconds) {
  if (argv.empty()) return std::nullopt;
  char pattern[] = "/tmp/perceptfoam_capture_XXXXXX";
  int fd = ::mkstemp(pattern);
  if (fd < 0) return std::nullopt;
  ::close(fd);
  std::string outputPath = pattern;
  std::optional<std::string> result;
  try {
    ChildProcess child = ChildProcess::start(argv, "", {}, outputPath);
    std::optional<ProcessStatus> status = child.waitFor(timeoutSeconds);
    if (!status) child.terminate(1.0);
    if (status && status->succeeded()) result = readWholeFile(outputPath);
  } catch (const std::exception&) {
    result.reset();
  }
  ::unlink(outputPath.c_str());
  return result;
}

}  // namespace perceptfoam
