// The output-folder lock across processes: a second taker is refused naming the first, a lock of
// a killed holder is taken over (also by several racing takers, one at a time), sub-folders of
// one output folder lock independently.
#include "driver/core/run_lock.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <sstream>

#include "tests/faults/fault_util.hpp"

namespace perceptfoam {
namespace {

using namespace faults;
using nlohmann::json;

// A child process that takes the lock of `folder`, writes one byte to `ready` and then waits
// until `release` can be read (or is killed).
struct Holder {
  pid_t pid = -1;
  int release = -1;

  static Holder start(const std::string& folder) {
    int ready[2], release[2];
    if (::pipe(ready) != 0 || ::pipe(release) != 0) throw std::runtime_error("pipe");
    Holder h;
    h.pid = ::fork();
    if (h.pid == 0) {
      ::close(ready[0]);
      ::close(release[1]);
      char c = 'x';
      try {
        RunLock lock(folder, {"holder", "--out", folder});
        if (::write(ready[1], &c, 1) != 1) ::_exit(3);
        if (::read(release[0], &c, 1) < 0) ::_exit(4);
        lock.release();
        ::_exit(0);
      } catch (...) {
        c = 'e';
        if (::write(ready[1], &c, 1) != 1) ::_exit(5);
        ::_exit(2);
      }
    }
    ::close(ready[1]);
    ::close(release[0]);
    char c = 0;
    if (::read(ready[0], &c, 1) != 1 || c != 'x') throw std::runtime_error("holder failed");
    ::close(ready[0]);
    h.release = release[1];
    return h;
  }
  int finish() {
    char c = 'r';
    if (::write(release, &c, 1) != 1) return -1;
    ::close(release);
    int status = 0;
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  void kill() {
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ::close(release);
  }
};

// The lock's files in `folder` (the lock, a taker's private record, a stale lock moved aside):
// every name that starts with .perceptfoam.lock, sorted.
std::vector<std::string> lockFiles(const std::string& folder) {
  std::vector<std::string> names;
  if (!fs::is_directory(folder)) return names;
  for (const fs::directory_entry& entry : fs::directory_iterator(folder)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(RunLock::kFileName, 0) == 0) names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}
const std::vector<std::string> kJustTheLock = {RunLock::kFileName};

// A child process that starts to take the lock of `folder` with the test hook
// PERCEPTFOAM_RUN_LOCK_TEST_PAUSE set, so that it waits inside the window between writing its
// record and making it the lock; returns its pid once it is there, -1 if it never got there. Once
// let go (`signal` removed) the child takes the lock, releases it and exits with 0.
pid_t takerPausedInTheWindow(const std::string& folder, const std::string& signal) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setenv("PERCEPTFOAM_RUN_LOCK_TEST_PAUSE", signal.c_str(), 1);
    try {
      { RunLock lock(folder, {"taker", "--out", folder}); }  // taken, then released
      ::_exit(0);
    } catch (...) {
      ::_exit(2);
    }
  }
  if (waitUntil([&] { return fs::exists(signal); }, 30)) return pid;
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  return -1;
}

TEST(RunLock, HolderIsWrittenAndTheFileGoesWithTheLock) {
  TempFolder dir;
  const std::string folder = dir.file("out/run");  // created by the lock
  {
    RunLock lock(folder, {"driver", "pretrain", "--out", folder});
    ASSERT_TRUE(fs::exists(RunLock::lockPath(folder)));
    const json j = json::parse(readText(RunLock::lockPath(folder)));
    EXPECT_EQ(j.at("pid").get<long>(), long(::getpid()));
    EXPECT_EQ(j.at("host").get<std::string>(), lockHostName());
    EXPECT_EQ(j.at("commandLine"), json({"driver", "pretrain", "--out", folder}));
    EXPECT_EQ(j.at("started").get<std::string>().size(), 20u);  // 2026-12-15T09:30:00Z
    ASSERT_TRUE(RunLock::holder(folder).has_value());
    EXPECT_EQ(lockFiles(folder), kJustTheLock) << "the taker's private record must be gone";
    // The same process again: refused too (a second run in one process is the same mistake).
    EXPECT_THROW(RunLock(folder, {"again"}), RunLockBusy);
    EXPECT_EQ(lockFiles(folder), kJustTheLock) << "a refused taker must remove its record";
    // A run that starts afresh clears its folder but keeps the lock.
    writeText(folder + "/old/file.txt", "x");
    removeFolderContents(folder);
    EXPECT_FALSE(fs::exists(folder + "/old"));
    EXPECT_TRUE(fs::exists(RunLock::lockPath(folder)));
  }
  EXPECT_EQ(lockFiles(folder), std::vector<std::string>{});
  EXPECT_FALSE(RunLock::holder(folder).has_value());
  // Moved locks release once.
  RunLock a(folder, {"a"});
  RunLock b = std::move(a);
  EXPECT_FALSE(a.held());
  EXPECT_TRUE(b.held());
  b.release();
  EXPECT_FALSE(fs::exists(RunLock::lockPath(folder)));
}

TEST(RunLock, SecondTakerInAnotherProcessIsRefusedNamingTheFirst) {
  TempFolder dir;
  const std::string folder = dir.file("run");
  Holder first = Holder::start(folder);
  // A file of the first run's: the refused second must leave it as it was (data lost otherwise).
  writeText(folder + "/results.txt", "the first run's results\n");
  const std::string message = errorOf([&] { RunLock(folder, {"second"}); });
  const std::string expected = folder + " is in use by pid " + std::to_string(first.pid) +
                               " on host " + lockHostName() + " since ";
  const bool named = message.rfind(expected, 0) == 0 &&
                     contains(message, ", command holder --out " + folder +
                                           "; wait for it or "
                                           "remove " +
                                           RunLock::lockPath(folder) + " if that process is gone");
  EXPECT_TRUE(named) << message;
  // refuseIfHeld (gen-case --force) refuses the same way; another folder is free.
  EXPECT_EQ(errorOf([&] { RunLock::refuseIfHeld(folder); }), message);
  EXPECT_EQ(errorOf([&] { RunLock(dir.file("other"), {"third"}); }), "(no error)");
  EXPECT_EQ(lockFiles(folder), kJustTheLock) << "the refused taker's record is left behind";
  const std::string lockText = readText(RunLock::lockPath(folder));
  EXPECT_EQ(first.finish(), 0);
  EXPECT_FALSE(fs::exists(RunLock::lockPath(folder)));
  // Once released the folder is free again.
  EXPECT_EQ(errorOf([&] { RunLock(folder, {"later"}); }), "(no error)");
  const bool kept = readText(folder + "/results.txt") == "the first run's results\n";
  EXPECT_TRUE(kept);
  recordFault("second run on a folder in use (other process)", 1, named && kept ? 1 : 0,
              kept ? 0 : 1);
}

TEST(RunLock, LockOfAKilledHolderIsTakenOverWithAMessage) {
  TempFolder dir;
  const std::string folder = dir.file("run");
  Holder first = Holder::start(folder);
  const long pid = first.pid;
  first.kill();  // SIGKILL: no destructor, the lock file stays
  ASSERT_TRUE(fs::exists(RunLock::lockPath(folder)));
  writeText(folder + "/checkpoint.json", "{\"step\": 10}");  // what the killed run left

  EXPECT_FALSE(RunLock::holder(folder).has_value());  // stale
  std::ostringstream messages;
  bool taken = false;
  {
    RunLock lock(folder, {"second"}, &messages);
    taken =
        json::parse(readText(RunLock::lockPath(folder))).at("pid").get<long>() == long(::getpid());
  }
  const bool told =
      contains(messages.str(), "taking over the stale lock " + RunLock::lockPath(folder) +
                                   " of pid " + std::to_string(pid)) &&
      contains(messages.str(), "(no process " + std::to_string(pid));
  EXPECT_TRUE(taken);
  EXPECT_TRUE(told) << messages.str();
  EXPECT_FALSE(fs::exists(RunLock::lockPath(folder)));
  const bool kept = readText(folder + "/checkpoint.json") == "{\"step\": 10}";
  EXPECT_TRUE(kept) << "taking the lock over must not touch the killed run's files";
  recordFault("stale lock of a killed run", 1, taken && told && kept ? 1 : 0, kept ? 0 : 1);
}

// A lock written by hand: a reused pid (ours, with another start time), a rebooted host, another
// host, an unreadable file.
TEST(RunLock, StaleAndForeignHoldersAreToldApart) {
  TempFolder dir;
  const std::string folder = dir.file("run");
  fs::create_directories(folder);
  const auto writeLock = [&](const json& j) { writeText(RunLock::lockPath(folder), j.dump()); };
  const json self = {{"pid", long(::getpid())},
                     {"host", lockHostName()},
                     {"started", "2026-01-01T00:00:00Z"},
                     {"commandLine", {"old"}}};
  std::ostringstream messages;
  json reused = self;
  reused["processStart"] = 1;  // not our start time
  writeLock(reused);
  EXPECT_EQ(errorOf([&] { RunLock(folder, {"x"}, &messages); }), "(no error)");
  EXPECT_TRUE(contains(messages.str(), "now belongs to another process")) << messages.str();

  json rebooted = self;
  rebooted["bootId"] = "not-this-boot";
  writeLock(rebooted);
  EXPECT_EQ(errorOf([&] { RunLock(folder, {"x"}, &messages); }), "(no error)");
  EXPECT_TRUE(contains(messages.str(), "this host rebooted since")) << messages.str();

  json foreign = self;
  foreign["host"] = "some-other-node";
  writeLock(foreign);
  EXPECT_TRUE(contains(errorOf([&] { RunLock(folder, {"x"}, &messages); }),
                       folder + " is in use by pid " + std::to_string(::getpid()) +
                           " on host some-other-node since 2026-01-01T00:00:00Z, command old"));

  writeText(RunLock::lockPath(folder), "{\"pid\": 12");
  EXPECT_EQ(errorOf([&] { RunLock(folder, {"x"}, &messages); }),
            RunLock::lockPath(folder) +
                " is not a readable lock (10 bytes); check that no process uses " + folder +
                ", then clear it with: rm '" + RunLock::lockPath(folder) + "'");
  EXPECT_EQ(lockFiles(folder), kJustTheLock);
}

// An empty lock file, as a driver of an older version left it when it was killed between creating
// its lock and writing it: refused with the command that clears it (quoted for the shell).
TEST(RunLock, EmptyLockOfAnOlderVersionIsReportedWithTheCommandThatClearsIt) {
  TempFolder dir;
  const std::string folder = dir.file("it's a run");
  fs::create_directories(folder);
  writeText(RunLock::lockPath(folder), "");
  const std::string message = errorOf([&] { RunLock(folder, {"x"}); });
  EXPECT_EQ(message, RunLock::lockPath(folder) +
                         " is empty (0 bytes), not a lock: a driver of an older version killed "
                         "while taking the lock leaves one; check that no process uses " +
                         folder + ", then clear it with: rm '" + dir.file("it'\\''s a run") +
                         "/.perceptfoam.lock'");
  EXPECT_EQ(lockFiles(folder), kJustTheLock) << "refused: the empty file stays, nothing is added";
  // The command it names clears it: the next run takes the folder.
  ASSERT_TRUE(contains(message, "clear it with: rm '")) << message;
  const std::string command = message.substr(message.find("rm '"));
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  EXPECT_EQ(errorOf([&] { RunLock(folder, {"x"}); }), "(no error)");
}

// A taker killed (SIGKILL) inside its window, after writing its record and before making it the
// lock: no lock is left (a lock is never visible half-written), so the next run takes the folder
// at once and without a takeover, and it removes the killed taker's record.
TEST(RunLock, TakerKilledInsideItsWindowLeavesNoLockALaterRunRefuses) {
  TempFolder dir;
  const std::string folder = dir.file("run");
  const pid_t taker = takerPausedInTheWindow(folder, dir.file("in-the-window"));
  ASSERT_GT(taker, 0) << "the taker never paused between writing its record and taking the lock "
                         "(PERCEPTFOAM_RUN_LOCK_TEST_PAUSE, driver/core/run_lock.cpp)";
  ::kill(taker, SIGKILL);
  ::waitpid(taker, nullptr, 0);
  const bool noLock = !fs::exists(RunLock::lockPath(folder));
  EXPECT_TRUE(noLock) << "a lock left by a taker killed inside its window: "
                      << readText(RunLock::lockPath(folder)).size() << " bytes";
  std::ostringstream messages;
  const std::string error = errorOf([&] {
    RunLock lock(folder, {"later"}, &messages);
    EXPECT_EQ(lockFiles(folder), kJustTheLock) << "the killed taker's record is left behind";
  });
  EXPECT_EQ(error, "(no error)");
  EXPECT_EQ(messages.str(), "") << "nothing to take over";
  EXPECT_EQ(lockFiles(folder), std::vector<std::string>{});
  recordFault("taker killed (SIGKILL) between writing its lock and taking it", 1,
              noLock && error == "(no error)" ? 1 : 0, 0);
}

// A taker removes only the records of takers gone from this host: one of another host (which
// cannot be checked) and one of a live process stay, and so they do when a run clears its folder
// (removing a record of a taker in its window would fail that taker's link).
TEST(RunLock, OnlyTheRecordsOfGoneTakersAreRemoved) {
  TempFolder dir;
  const std::string folder = dir.file("run");
  fs::create_directories(folder);
  pid_t dead = ::fork();
  if (dead == 0) ::_exit(0);
  ::waitpid(dead, nullptr, 0);
  const std::string lock = RunLock::lockPath(folder);
  const std::string gone = lock + ".tmp." + std::to_string(dead) + ".0.0." + lockHostName();
  const std::string live = lock + ".tmp.1.0.3." + lockHostName();  // pid 1: init, alive
  const std::string foreign = lock + ".tmp." + std::to_string(dead) + ".0.0.some-other.node";
  for (const std::string& record : {gone, live, foreign}) writeText(record, "{}");
  {
    RunLock taken(folder, {"x"});
    EXPECT_FALSE(fs::exists(gone));
    EXPECT_TRUE(fs::exists(live));
    EXPECT_TRUE(fs::exists(foreign));
    writeText(folder + "/result.txt", "x");
    removeFolderContents(folder);
    EXPECT_FALSE(fs::exists(folder + "/result.txt"));
    EXPECT_TRUE(fs::exists(lock) && fs::exists(live) && fs::exists(foreign));
  }
  EXPECT_FALSE(fs::exists(lock));
  EXPECT_TRUE(fs::exists(live) && fs::exists(foreign)) << "released: the others' records stay";
}

// The hook lets the taker go on once its file is removed: it then holds the lock as usual.
TEST(RunLock, TakerPausedInsideItsWindowGoesOnToHoldTheLock) {
  TempFolder dir;
  const std::string folder = dir.file("run");
  const std::string signal = dir.file("in-the-window");
  const pid_t taker = takerPausedInTheWindow(folder, signal);
  ASSERT_GT(taker, 0);
  fs::remove(signal);
  int status = 0;
  ::waitpid(taker, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_EQ(lockFiles(folder), std::vector<std::string>{}) << "released on exit";
}

// Eight processes find the same stale lock at once: they take it one at a time, never two.
TEST(RunLock, RacingTakersOfAStaleLockHoldItOneAtATime) {
  TempFolder dir;
  const std::string folder = dir.file("run");
  fs::create_directories(folder);
  pid_t dead = ::fork();
  if (dead == 0) ::_exit(0);
  ::waitpid(dead, nullptr, 0);
  writeText(RunLock::lockPath(folder), json({{"pid", long(dead)},
                                             {"host", lockHostName()},
                                             {"started", "2026-01-01T00:00:00Z"},
                                             {"commandLine", {"dead"}}})
                                           .dump());
  int go[2];
  ASSERT_EQ(::pipe(go), 0);
  const int takers = 8;
  std::vector<pid_t> children;
  for (int k = 0; k < takers; ++k) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::close(go[1]);
      char c;
      if (::read(go[0], &c, 1) < 0) ::_exit(9);  // all start together
      std::ostringstream quiet;
      try {
        RunLock lock(folder, {"taker", std::to_string(k)}, &quiet);
        // While holding: nobody else may be inside.
        const std::string inside = folder + "/inside";
        const int fd = ::open(inside.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
        if (fd < 0) ::_exit(3);  // two holders at once
        ::close(fd);
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        ::unlink(inside.c_str());
        ::_exit(0);  // held it; _exit skips the destructor, so the lock is stale for the next
      } catch (const RunLockBusy&) {
        ::_exit(1);  // refused: someone held it
      } catch (...) {
        ::_exit(2);
      }
    }
    children.push_back(pid);
  }
  ::close(go[0]);
  ::close(go[1]);  // EOF: go
  int held = 0, refused = 0, overlaps = 0, errors = 0;
  for (pid_t pid : children) {
    int status = 0;
    ::waitpid(pid, &status, 0);
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    held += code == 0, refused += code == 1, overlaps += code == 3;
    errors += code != 0 && code != 1 && code != 3;
  }
  // Each holder _exits without releasing, so its lock is stale for the next: every taker either
  // held it alone or was refused by a live holder.
  EXPECT_GE(held, 1);
  EXPECT_EQ(overlaps, 0);
  EXPECT_EQ(errors, 0);
  EXPECT_EQ(held + refused, takers);
  recordFault("stale lock taken over by 8 racing processes", 1,
              held >= 1 && overlaps == 0 && errors == 0 ? 1 : 0, overlaps);
}

TEST(RunLock, SubFoldersOfOneOutputFolderAreIndependent) {
  TempFolder dir;
  // Two rl runs in one OUT: OUT/pretrained-seed0 and OUT/baseline-seed0.
  Holder first = Holder::start(dir.file("out/pretrained-seed0"));
  writeText(dir.file("out/pretrained-seed0/log.jsonl"), "{\"episode\": 1}\n");
  bool ok = errorOf([&] { RunLock(dir.file("out/baseline-seed0"), {"second"}); }) == "(no error)";
  EXPECT_TRUE(ok);
  EXPECT_EQ(first.finish(), 0);
  const bool kept = readText(dir.file("out/pretrained-seed0/log.jsonl")) == "{\"episode\": 1}\n";
  EXPECT_TRUE(kept);
  recordFault("two runs on different sub-runs of one output folder", 1, ok && kept ? 1 : 0,
              kept ? 0 : 1);
}

TEST(RunLock, WaitForTakesTheFolderOnceItIsFree) {
  TempFolder dir;
  const std::string folder = dir.file("developed");
  Holder first = Holder::start(folder);
  std::ostringstream messages;
  EXPECT_THROW(RunLock::waitFor(folder, {"impatient"}, 0.2, &messages, 0.05), RunLockBusy);
  std::thread releaser([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    first.finish();
  });
  RunLock lock = RunLock::waitFor(folder, {"patient"}, 30, &messages, 0.05);
  releaser.join();
  EXPECT_TRUE(lock.held());
  EXPECT_TRUE(contains(messages.str(), "waiting for " + folder + " (in use by pid "))
      << messages.str();
}

}  // namespace
}  // namespace perceptfoam
