#include "driver/core/process.hpp"

#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

using Clock = std::chrono::steady_clock;

ChildProcess shell(const std::string& script, const std::string& log = "",
                   const std::string& dir = "", std::map<std::string, std::string> env = {}) {
  return ChildProcess::start({"/bin/sh", "-c", script}, dir, env, log);
}

// True once `pid` no longer exists (or is only a zombie waiting for a reaper we do not control).
bool processGone(pid_t pid, double waitSeconds = 3.0) {
  auto deadline = Clock::now() + std::chrono::milliseconds(int(waitSeconds * 1000));
  while (true) {
    std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
    std::string pidText, name, state;
    if (!(stat >> pidText >> name >> state) || state == "Z") return true;
    if (Clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

pid_t readPid(const std::string& path) {
  for (int i = 0; i < 300; ++i) {
    std::ifstream in(path);
    long pid = 0;
    if (in >> pid && pid > 0) return pid_t(pid);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return -1;
}

TEST(Process, ExitCodesAreReported) {
  ChildProcess ok = shell("exit 0");
  ProcessStatus status = *ok.waitFor(10);
  EXPECT_TRUE(status.succeeded());
  ChildProcess three = shell("exit 3");
  status = *three.waitFor(10);
  EXPECT_EQ(status.state, ProcessStatus::State::Exited);
  EXPECT_EQ(status.code, 3);
  EXPECT_EQ(status.describe(), "exited with code 3");
  EXPECT_EQ(three.poll().code, 3);  // stays the same after the end
}

TEST(Process, DeathBySignalIsReported) {
  ChildProcess child = shell("kill -9 $$");
  ProcessStatus status = *child.waitFor(10);
  EXPECT_EQ(status.state, ProcessStatus::State::Killed);
  EXPECT_EQ(status.code, SIGKILL);
  EXPECT_EQ(status.describe(), "killed by signal 9 (Killed)");
}

TEST(Process, OutputWorkingFolderAndEnvironment) {
  TempFolder folder;
  std::string log = folder.file("solver.log");
  writeText(log, "earlier run\n");
  ChildProcess child = shell("echo out; echo err >&2; pwd; echo \"$PERCEPTFOAM_X $HOME_SET\"", log,
                             folder.path(), {{"PERCEPTFOAM_X", "x1"}, {"HOME_SET", "yes"}});
  ASSERT_TRUE(child.waitFor(10)->succeeded());
  EXPECT_EQ(readText(log), "earlier run\nout\nerr\n" + folder.path() + "\nx1 yes\n");
}

TEST(Process, TimeoutThenTerminate) {
  ChildProcess child = shell("sleep 30");
  auto begin = Clock::now();
  EXPECT_FALSE(child.waitFor(0.2).has_value());
  EXPECT_GE(Clock::now() - begin, std::chrono::milliseconds(200));
  EXPECT_TRUE(child.poll().running());
  ProcessStatus status = child.terminate(5);
  EXPECT_EQ(status.state, ProcessStatus::State::Killed);
  EXPECT_EQ(status.code, SIGTERM);
  // Ended by the signal, not by `sleep 30` running out: a bound far from any load's delay.
  EXPECT_LT(Clock::now() - begin, std::chrono::seconds(25));
}

TEST(Process, TerminateEscalatesToSigkillAndKillsTheWholeGroup) {
  TempFolder folder;
  std::string pidFile = folder.file("pid");
  ChildProcess child = shell("trap '' TERM; sleep 30 & echo $! > " + pidFile + "; wait; wait");
  pid_t grandchild = readPid(pidFile);
  ASSERT_GT(grandchild, 0);
  auto begin = Clock::now();
  ProcessStatus status = child.terminate(0.3);
  EXPECT_EQ(status.code, SIGKILL);
  // Escalated after the 0.3 s grace, not after the trapped `sleep 30` ended by itself.
  EXPECT_LT(Clock::now() - begin, std::chrono::seconds(25));
  EXPECT_TRUE(processGone(grandchild));
}

TEST(Process, LeftoversOfADeadLeaderAreKilled) {
  TempFolder folder;
  std::string pidFile = folder.file("pid");
  ChildProcess child = shell("sleep 30 & echo $! > " + pidFile + "; exit 4");
  EXPECT_EQ(child.waitFor(10)->code, 4);
  pid_t grandchild = readPid(pidFile);
  ASSERT_GT(grandchild, 0);
  EXPECT_TRUE(processGone(grandchild));
}

TEST(Process, StoppedChildCanBeTerminated) {
  ChildProcess child = shell("sleep 30");
  child.signalGroup(SIGSTOP);
  EXPECT_FALSE(child.waitFor(0.1).has_value());
  EXPECT_EQ(child.terminate(2).code, SIGTERM);
}

TEST(Process, DestructorStopsARunningChild) {
  pid_t pid;
  {
    ChildProcess child = shell("sleep 30");
    pid = child.pid();
    ChildProcess moved = std::move(child);  // ownership moves; only one stop
    EXPECT_EQ(moved.pid(), pid);
  }
  EXPECT_TRUE(processGone(pid, 10));  // waits until gone, up to a limit a loaded machine meets
}

TEST(Process, StartFailuresAreClear) {
  try {
    ChildProcess::start({"/nonexistent/overPimpleDyMFoam"}, "", {}, "");
    FAIL();
  } catch (const ProcessError& error) {
    EXPECT_EQ(std::string(error.what()),
              "cannot run '/nonexistent/overPimpleDyMFoam': No such file or directory");
  }
  try {
    ChildProcess::start({"no-such-program-perceptfoam"}, "", {}, "");
    FAIL();
  } catch (const ProcessError& error) {
    EXPECT_EQ(std::string(error.what()),
              "cannot run 'no-such-program-perceptfoam': No such file or directory");
  }
  EXPECT_THROW(ChildProcess::start({"/bin/true"}, "/nonexistent/case", {}, ""), ProcessError);
  EXPECT_THROW(ChildProcess::start({"/bin/true"}, "", {}, "/nonexistent/log/run.log"),
               ProcessError);
  EXPECT_THROW(ChildProcess::start({}, "", {}, ""), ProcessError);
}

TEST(TailOfFile, ReturnsTheLastLines) {
  TempFolder folder;
  std::string path = folder.file("log");
  std::string text;
  for (int i = 1; i <= 2000; ++i) text += "line " + std::to_string(i) + "\n";  // > one block
  writeText(path, text);
  EXPECT_EQ(tailOfFile(path, 3), "line 1998\nline 1999\nline 2000");
  EXPECT_EQ(tailOfFile(path, 1), "line 2000");
  EXPECT_EQ(tailOfFile(path, 5000), text.substr(0, text.size() - 1));
  writeText(path, "a\nb\nc");  // no final newline
  EXPECT_EQ(tailOfFile(path, 2), "b\nc");
  EXPECT_EQ(tailOfFile(folder.file("missing"), 3), "");
}

TEST(CaptureOutput, ReturnsStdoutOrNothing) {
  EXPECT_EQ(captureOutput({"/bin/echo", "hi"}), std::optional<std::string>("hi\n"));
  EXPECT_FALSE(captureOutput({"/bin/sh", "-c", "exit 1"}).has_value());
  EXPECT_FALSE(captureOutput({"/nonexistent"}).has_value());
  EXPECT_FALSE(captureOutput({"/bin/sleep", "5"}, 0.2).has_value());
}

}  // namespace
}  // namespace perceptfoam
