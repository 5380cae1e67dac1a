// The output-folder lock: one driver invocation per unit of work (an rl run folder
// OUT/<encoder>-seed<S>, a data-set case OUT/<set>, a pretrain/perceive/sensitivity/validate OUT,
// a simulated case), so that two invocations pointed at the same folder cannot both write it.
//
// Taking the lock on folder F writes who takes it to a private record beside the lock
// (F/.perceptfoam.lock.tmp.<pid>.<start>.<n>.<host>, created with O_CREAT | O_EXCL), then link()s
// the record into place as F/.perceptfoam.lock (atomic, also on NFS and Lustre; it fails with
// EEXIST while a lock exists) and removes the record's name. So a lock file is never seen
// half-written, and a taker killed before the link leaves no lock, only its record, which the next
// taker removes once that process is gone. The lock holds:
//
//   {"pid": 123, "host": "node12", "started": "2026-12-15T09:30:00Z",
//    "commandLine": ["driver", "pretrain", "--out", "F"],
//    "bootId": "6f1c...", "processStart": 4711}
//
// A second taker is refused with an error naming the holder ("F is in use by pid 123 on host node12
// since ..., command ...; wait for it or remove F/.perceptfoam.lock if that process is gone"). A
// lock left by a process that is gone from this host (no such pid, the pid now belongs to another
// process, or the host rebooted since) is stale: it is taken over with a message. A lock taken on
// another host cannot be checked from here and counts as held. A lock file that does not parse
// (empty: what an older version killed while taking the lock left) is refused with the command
// that clears it. The destructor removes the file.
//
// Test hook: with PERCEPTFOAM_RUN_LOCK_TEST_PAUSE=FILE in the environment, a taker that has
// written its record and not yet linked it creates FILE and waits while FILE exists (at most 60 s),
// so that a test can kill it inside that window (tests/faults).
#pragma once

#include <iosfwd>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace perceptfoam {

// The contents of a lock file.
struct LockHolder {
  long pid = 0;
  std::string host;
  std::string started;  // UTC, ISO 8601
  std::vector<std::string> commandLine;
  std::string bootId;                   // /proc/sys/kernel/random/boot_id; "" if unknown
  unsigned long long processStart = 0;  // /proc/<pid>/stat start time (clock ticks); 0 if unknown

  // "pid 123 on host node12 since 2026-12-15T09:30:00Z, command driver pretrain --out F"
  std::string describe() const;
};

class RunLockError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The folder is in use by a live (or unverifiable) holder.
class RunLockBusy : public RunLockError {
 public:
  RunLockBusy(const std::string& message, LockHolder holder)
      : RunLockError(message), holder_(std::move(holder)) {}
  const LockHolder& holder() const { return holder_; }

 private:
  LockHolder holder_;
};

class RunLock {
 public:
  static constexpr const char* kFileName = ".perceptfoam.lock";

  // Creates `folder` (with its parents) when missing and takes its lock. Throws RunLockBusy when a
  // live process holds it, RunLockError when the lock cannot be written (e.g. disk full: then no
  // lock file is left). Messages about a stale lock taken over go to `messages` (std::cerr when
  // nullptr).
  RunLock(const std::string& folder, const std::vector<std::string>& commandLine,
          std::ostream* messages = nullptr);
  // Like the constructor, but while the folder is busy waits (checking every `pollSeconds`, with
  // one message) up to `timeoutSeconds`, then throws the RunLockBusy of the last try.
  static RunLock waitFor(const std::string& folder, const std::vector<std::string>& commandLine,
                         double timeoutSeconds, std::ostream* messages = nullptr,
                         double pollSeconds = 1.0);
  ~RunLock();
  RunLock(RunLock&& other) noexcept;
  RunLock& operator=(RunLock&& other) noexcept;
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;

  // Removes the lock file now (if it is still this lock's); the destructor then does nothing.
  void release();
  bool held() const { return !path_.empty(); }
  const std::string& folder() const { return folder_; }
  const std::string& path() const { return path_; }

  // F/.perceptfoam.lock
  static std::string lockPath(const std::string& folder);
  // A file name of the lock's: the lock, a taker's record, a stale lock being moved aside (every
  // name that starts with .perceptfoam.lock). Not part of a folder's contents.
  static bool isLockFile(const std::string& name);
  // The holder of `folder`'s lock when one is held by a live (or unverifiable) process; nullopt
  // when there is no lock file or it is stale.
  static std::optional<LockHolder> holder(const std::string& folder);
  // Throws the RunLockBusy the constructor would throw when `folder` is held; does nothing when it
  // is free or the lock is stale (for commands that replace a folder, e.g. gen-case --force).
  static void refuseIfHeld(const std::string& folder);

 private:
  RunLock() = default;
  std::string folder_, path_, text_;
  long ownerPid_ = 0;
};

// Everything inside `folder` except its lock files (isLockFile) is removed (a run that starts
// afresh in a folder it holds the lock of). A missing folder is created.
void removeFolderContents(const std::string& folder);

// This host's name (gethostname), as written into lock files and manifests.
std::string lockHostName();

}  // namespace perceptfoam
