// Two driver invocations on one output folder (the real binary, build/driver/driver): the second
// is refused with an error naming the first while the first runs (held stopped by SIGSTOP once
// its lock exists, so the overlap is certain), the first then finishes with the undisturbed
// result; a driver killed with SIGKILL leaves a stale lock the next run takes over; rl runs of
// two encoders share one OUT.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <iostream>
#include <sstream>

#include "driver/core/run_lock.hpp"
#include "driver/stages/pretrain.hpp"
#include "driver/stages/rl.hpp"
#include "tests/faults/fault_util.hpp"
#include "tests/faults/stages.hpp"

namespace perceptfoam {
namespace {

using namespace faults;

class SameFolder : public ::testing::Test {
 protected:
  void SetUp() override {
    writeDataSet(dir_.file("train.h5"), waveDataSet(300));
    json config = faultPretrainConfig();
    config["steps"] = 60;
    pretrainConfig_ = writeJson(dir_.file("pretrain.json"), config);
    std::ostringstream log;
    runPretrain(
        pretrainOptions(dir_.file("train.h5"), dir_.file("reference"), pretrainConfig_, log));
  }
  std::vector<std::string> pretrainArgs(const std::string& out) const {
    return {"pretrain", "--data",   dir_.file("train.h5"), "--config", pretrainConfig_, "--out",
            out,        "--no-plot"};
  }
  bool sameAsReference(const std::string& out) const {
    return readText(out + "/loss.jsonl") == readText(dir_.file("reference/loss.jsonl")) &&
           readText(out + "/encoder.json") == readText(dir_.file("reference/encoder.json"));
  }
  // Waits for `lock` to exist while `first` runs, then stops `first` (SIGSTOP). False if it ended
  // (or 60 s passed) without ever taking the lock. A lock that exists is whole: its taker writes
  // it under a private name and links it into place (run_lock.cpp).
  static bool stopOnceLocked(const Launched& first, const std::string& lock) {
    const bool seen = waitUntil(
        [&] {
          if (fs::exists(lock)) return true;
          siginfo_t info{};  // ended? (WNOWAIT: left for waitDriver to reap)
          return ::waitid(P_PID, id_t(first.pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 &&
                 info.si_pid == first.pid;
        },
        60);
    if (!seen || !fs::exists(lock)) return false;
    ::kill(first.pid, SIGSTOP);
    return true;
  }

  TempFolder dir_;
  std::string pretrainConfig_;
};

TEST_F(SameFolder, SecondPretrainIsRefusedNamingTheFirstWhichEndsUndisturbed) {
  const std::string out = dir_.file("run");
  const Launched first = launchDriver(pretrainArgs(out), dir_.file("first.log"));
  ASSERT_TRUE(stopOnceLocked(first, RunLock::lockPath(out))) << readText(first.output);
  const DriverResult second = runDriver(pretrainArgs(out), dir_.file("second.log"));
  ::kill(first.pid, SIGCONT);
  const int firstCode = waitDriver(first);
  const bool refused =
      second.exitCode == 1 &&
      contains(second.output, "driver: " + out + " is in use by pid " + std::to_string(first.pid) +
                                  " on host " + lockHostName() + " since ") &&
      contains(second.output, " pretrain --data " + dir_.file("train.h5")) &&
      contains(second.output, "wait for it or remove " + RunLock::lockPath(out));
  const bool same = firstCode == 0 && sameAsReference(out) && !fs::exists(RunLock::lockPath(out));
  EXPECT_TRUE(refused) << second.exitCode << ": " << second.output;
  EXPECT_TRUE(same) << firstCode << ": " << readText(first.output);
  recordFault("second driver on a folder in use (pretrain)", 1, refused && same ? 1 : 0,
              same ? 0 : 1);
}

TEST_F(SameFolder, LockOfAKilledDriverIsTakenOverByTheNextRun) {
  const std::string out = dir_.file("run");
  const Launched first = launchDriver(pretrainArgs(out), dir_.file("first.log"));
  ASSERT_TRUE(stopOnceLocked(first, RunLock::lockPath(out))) << readText(first.output);
  ::kill(first.pid, SIGKILL);
  waitDriver(first);
  ASSERT_TRUE(fs::exists(RunLock::lockPath(out)));  // left behind
  std::vector<std::string> args = pretrainArgs(out);
  if (fs::exists(out + "/checkpoint.json")) args.push_back("--resume");
  const DriverResult next = runDriver(args, dir_.file("next.log"));
  const bool took = next.exitCode == 0 &&
                    contains(next.output, "taking over the stale lock " + RunLock::lockPath(out) +
                                              " of pid " + std::to_string(first.pid)) &&
                    contains(next.output, "(no process " + std::to_string(first.pid));
  const bool same = sameAsReference(out) && !fs::exists(RunLock::lockPath(out));
  EXPECT_TRUE(took) << next.exitCode << ": " << next.output;
  EXPECT_TRUE(same);
  recordFault("driver killed (SIGKILL), its lock left behind (pretrain)", 1, took && same ? 1 : 0,
              same ? 0 : 1);
}

// The driver killed (SIGKILL) while it takes its lock, between writing its record and linking it
// into place (held there by the test hook PERCEPTFOAM_RUN_LOCK_TEST_PAUSE): it leaves no lock, and
// the next run starts at once, with no takeover, and ends with the undisturbed result.
TEST_F(SameFolder, DriverKilledWhileTakingItsLockLeavesNoLockTheNextRunRefuses) {
  const std::string out = dir_.file("run");
  const std::string signal = dir_.file("in-the-window");
  ::setenv("PERCEPTFOAM_RUN_LOCK_TEST_PAUSE", signal.c_str(), 1);
  const Launched first = launchDriver(pretrainArgs(out), dir_.file("first.log"));
  ::unsetenv("PERCEPTFOAM_RUN_LOCK_TEST_PAUSE");
  const bool inWindow = waitUntil([&] { return fs::exists(signal); }, 60);
  ::kill(first.pid, SIGKILL);
  waitDriver(first);
  ASSERT_TRUE(inWindow) << "the driver never paused while taking its lock: "
                        << readText(first.output);
  const bool noLock = !fs::exists(RunLock::lockPath(out));
  EXPECT_TRUE(noLock) << "the killed driver left a lock of "
                      << readText(RunLock::lockPath(out)).size() << " bytes";
  const DriverResult next = runDriver(pretrainArgs(out), dir_.file("next.log"));
  const bool started = next.exitCode == 0 && !contains(next.output, "stale lock");
  bool clean = true;  // no lock file, and no taker's record, is left
  for (const fs::directory_entry& entry : fs::directory_iterator(out))
    clean = clean && entry.path().filename().string().rfind(RunLock::kFileName, 0) != 0;
  const bool same = sameAsReference(out);
  EXPECT_TRUE(started) << next.exitCode << ": " << next.output;
  EXPECT_TRUE(clean);
  EXPECT_TRUE(same);
  recordFault("driver killed (SIGKILL) while taking its lock (pretrain)", 1,
              noLock && started && clean && same ? 1 : 0, same ? 0 : 1);
}

// The driver killed (SIGKILL) at five moments of a pretraining run, chosen by its own progress
// (the loss.jsonl line count, not a sleep): before the first checkpoint, as a checkpoint is being
// written (each one follows the log line of its step), between checkpoints, and near the end.
// Each resume (--resume when a checkpoint exists, else a fresh start) must end with the
// undisturbed run's loss.jsonl and encoder.json byte for byte.
TEST_F(SameFolder, DriverKilledMidTrainingResumesToTheUndisturbedResult) {
  // logEvery 5, checkpointEvery 10, 60 steps: line k is step 5 (k - 1); lines 3, 5, 9 are
  // checkpoint steps.
  const std::vector<size_t> killAtLines = {2, 3, 6, 9, 12};
  int runs = 0, survived = 0, lost = 0;
  for (const size_t line : killAtLines) {
    SCOPED_TRACE("kill at loss line " + std::to_string(line));
    const std::string out = dir_.file("killed-" + std::to_string(line));
    const Launched first = launchDriver(pretrainArgs(out), dir_.file("killed.log"));
    bool ended = false;
    const bool reached = waitUntil(
        [&] {
          int status = 0;
          if (::waitpid(first.pid, &status, WNOHANG) == first.pid) return ended = true;
          return fs::exists(out + "/loss.jsonl") &&
                 readJsonLines(out + "/loss.jsonl").size() >= line;
        },
        120);
    ASSERT_TRUE(reached && !ended)
        << "the run ended before the kill point: " << readText(first.output);
    ::kill(first.pid, SIGKILL);
    ASSERT_EQ(waitDriver(first), 128 + SIGKILL);
    std::vector<std::string> args = pretrainArgs(out);
    const bool checkpoint =
        fs::exists(out + "/checkpoint.json") || fs::exists(out + "/checkpoint.prev.json");
    if (checkpoint) args.push_back("--resume");
    std::cout << "killed after " << readJsonLines(out + "/loss.jsonl").size()
              << " loss lines (target " << line << "), "
              << (checkpoint ? "resumed from its checkpoint" : "no checkpoint: started again")
              << std::endl;
    const DriverResult next = runDriver(args, dir_.file("resumed.log"));
    const bool same = next.exitCode == 0 && sameAsReference(out);
    EXPECT_TRUE(same) << next.exitCode << ": " << next.output;
    ++runs;
    survived += same;
    lost += !same;
  }
  recordFault("driver killed (SIGKILL) mid-training at 5 moments, resumed (pretrain)", runs,
              survived, lost);
}

class SameRlFolder : public SameFolder {
 protected:
  std::vector<std::string> rlArgs(const std::string& out, const std::string& encoder) const {
    return {"rl",      "--environment", "synthetic", "--preset", "reduced", "--config",
            rlConfig_, "--encoder",     encoder,     "--out",    out,       "--no-plot"};
  }
  void SetUp() override {
    rlConfig_ = writeJson(dir_.file("rl.json"), tinyRlConfig());
    std::ostringstream log;
    RlOptions o = syntheticRl(dir_.file("rl-reference"), rlConfig_, log);
    o.encoders = {"baseline", "random"};
    runRl(o);
  }
  std::string rlConfig_;
};

// The same rl run (encoder and seed) twice on one OUT: the run folder OUT/baseline-seed0 is the
// unit of work, so the second must be refused while the first holds it.
TEST_F(SameRlFolder, SecondRlOnTheSameRunFolderIsRefusedNamingTheFirst) {
  const std::string out = dir_.file("rl");
  const std::string lock = RunLock::lockPath(out + "/baseline-seed0");
  const Launched first = launchDriver(rlArgs(out, "baseline"), dir_.file("first.log"));
  const bool locked = stopOnceLocked(first, lock);
  EXPECT_TRUE(locked) << "rl never locked " << out + "/baseline-seed0"
                      << " (driver/rl.cpp: RunLock per run folder, see docs/faults.md)";
  const DriverResult second = runDriver(rlArgs(out, "baseline"), dir_.file("second.log"));
  if (locked) ::kill(first.pid, SIGCONT);
  const int firstCode = waitDriver(first);
  const bool refused =
      second.exitCode == 1 && contains(second.output, out + "/baseline-seed0 is in use by pid " +
                                                          std::to_string(first.pid));
  const bool same = firstCode == 0 && curveOf(out + "/baseline-seed0") ==
                                          curveOf(dir_.file("rl-reference/baseline-seed0"));
  EXPECT_TRUE(refused) << second.exitCode << ": " << second.output;
  EXPECT_TRUE(same) << firstCode << ": " << readText(first.output);
  recordFault("second driver on a run folder in use (rl)", 1, locked && refused && same ? 1 : 0,
              same ? 0 : 1);
}

// Two encoders in one OUT at once (OUT/baseline-seed0 and OUT/random-seed0): both finish with the
// results of runs made alone.
TEST_F(SameRlFolder, RlRunsOfTwoEncodersShareOneOutputFolder) {
  const std::string out = dir_.file("rl");
  const Launched first = launchDriver(rlArgs(out, "baseline"), dir_.file("first.log"));
  // Overlap them: the second starts once the first has made OUT/developed.
  const bool started = waitUntil([&] { return fs::exists(out + "/developed/developed.json"); }, 60);
  EXPECT_TRUE(started) << readText(first.output);
  const DriverResult second = runDriver(rlArgs(out, "random"), dir_.file("second.log"));
  const int firstCode = waitDriver(first);
  const bool same =
      firstCode == 0 && second.exitCode == 0 &&
      curveOf(out + "/baseline-seed0") == curveOf(dir_.file("rl-reference/baseline-seed0")) &&
      curveOf(out + "/random-seed0") == curveOf(dir_.file("rl-reference/random-seed0"));
  EXPECT_TRUE(same) << readText(first.output) << "\n" << second.output;
  recordFault("rl runs of two encoders in one output folder at once", 1, same ? 1 : 0,
              same ? 0 : 1);
}

}  // namespace
}  // namespace perceptfoam
