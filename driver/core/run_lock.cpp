#include "driver/core/run_lock.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "driver/core/file_util.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

std::string utcNowText() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

std::string bootId() {
  std::ifstream in("/proc/sys/kernel/random/boot_id");
  std::string id;
  std::getline(in, id);
  return trimmed(id);
}

// From /proc/<pid>/stat: the state (field 3; 'Z' for an exited process not yet reaped) and the
// start time after boot (field 22, clock ticks), which with the pid names one process, so a reused
// pid is not mistaken for the holder. Start 0 when unknown.
struct ProcessStat {
  char state = '?';
  unsigned long long start = 0;
};
ProcessStat processStat(long pid) {
  ProcessStat result;
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat;
  std::getline(in, stat);
  const auto close = stat.rfind(')');
  if (close == std::string::npos) return result;
  std::istringstream fields(stat.substr(close + 1));
  std::string field;
  for (int k = 3; k <= 22 && fields >> field; ++k) {
    if (k == 3) result.state = field.empty() ? '?' : field[0];
    if (k == 22) result.start = std::strtoull(field.c_str(), nullptr, 10);
  }
  return result;
}

std::string joined(const std::vector<std::string>& words) {
  std::string text;
  for (const std::string& w : words) text += (text.empty() ? "" : " ") + w;
  return text.empty() ? "(unknown)" : text;
}

json holderJson(const LockHolder& h) {
  return {{"pid", h.pid},         {"host", h.host},
          {"started", h.started}, {"commandLine", h.commandLine},
          {"bootId", h.bootId},   {"processStart", h.processStart}};
}

std::optional<LockHolder> parseHolder(const std::string& text) {
  try {
    const json j = json::parse(text);
    LockHolder h;
    h.pid = j.at("pid").get<long>();
    h.host = j.at("host").get<std::string>();
    h.started = j.value("started", std::string("?"));
    h.commandLine = j.value("commandLine", std::vector<std::string>{});
    h.bootId = j.value("bootId", std::string());
    h.processStart = j.value("processStart", 0ULL);
    if (h.pid <= 0) return std::nullopt;
    return h;
  } catch (const json::exception&) {
    return std::nullopt;
  }
}

// The whole file, or nullopt when it does not exist (any other error throws).
std::optional<std::string> readIfExists(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) return std::nullopt;
    throw RunLockError(path + ": cannot read the lock (" + systemErrorText(errno) + ")");
  }
  std::string text;
  char buffer[4096];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    text.append(buffer, size_t(n));
  }
  ::close(fd);
  return text;
}

// Why the holder is gone ("" when it may still be running: alive here, or on another host).
std::string goneReason(const LockHolder& h) {
  if (h.host != lockHostName()) return "";
  const std::string boot = bootId();
  if (!h.bootId.empty() && !boot.empty() && h.bootId != boot) return "this host rebooted since";
  if (::kill(pid_t(h.pid), 0) != 0 && errno == ESRCH)
    return "no process " + std::to_string(h.pid) + " on this host";
  const ProcessStat stat = processStat(h.pid);
  if (h.processStart != 0 && stat.start != 0 && stat.start != h.processStart)
    return "pid " + std::to_string(h.pid) + " now belongs to another process";
  if (stat.state == 'Z') return "process " + std::to_string(h.pid) + " has exited";
  return "";
}

// `text` in single quotes for a POSIX shell.
std::string shellQuoted(const std::string& text) {
  std::string quoted = "'";
  for (const char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

// A lock file that does not parse: none is written by this version (a lock appears whole or not
// at all), so it is an older version's, killed while taking the lock, or a file made by hand.
std::string unreadableMessage(const std::string& folder, const std::string& path, size_t bytes) {
  const std::string what = bytes == 0
                               ? " is empty (0 bytes), not a lock: a driver of an older "
                                 "version killed while taking the lock leaves one"
                               : " is not a readable lock (" + std::to_string(bytes) + " bytes)";
  return path + what + "; check that no process uses " + folder + ", then clear it with: rm " +
         shellQuoted(path);
}

// A taker's private record, written whole before link() makes it the lock:
// F/.perceptfoam.lock.tmp.<pid>.<processStart>.<n>.<host> (n counts the records of one process).
constexpr const char* kRecordInfix = ".tmp.";

std::string recordPath(const std::string& lockPath, const LockHolder& self, unsigned n) {
  return lockPath + kRecordInfix + std::to_string(self.pid) + "." +
         std::to_string(self.processStart) + "." + std::to_string(n) + "." + self.host;
}

// The taker a record's name stands for; nullopt for any other name.
std::optional<LockHolder> recordTaker(const std::string& name) {
  const std::string prefix = std::string(RunLock::kFileName) + kRecordInfix;
  if (name.rfind(prefix, 0) != 0) return std::nullopt;
  std::istringstream fields(name.substr(prefix.size()));
  LockHolder taker;
  unsigned n = 0;
  char dot1 = 0, dot2 = 0, dot3 = 0;
  if (!(fields >> taker.pid >> dot1 >> taker.processStart >> dot2 >> n >> dot3) || dot1 != '.' ||
      dot2 != '.' || dot3 != '.' || taker.pid <= 0)
    return std::nullopt;
  std::getline(fields, taker.host);
  if (taker.host.empty()) return std::nullopt;
  return taker;
}

// Writes `text` to a new private record beside the lock `path` and returns the record's path. On
// failure no record is left.
std::string writeRecord(const std::string& path, const LockHolder& self, const std::string& text) {
  static std::atomic<unsigned> count{0};
  for (int attempt = 0; attempt < 100; ++attempt) {
    const std::string record = recordPath(path, self, count++);
    const int fd = ::open(record.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0 && errno == EEXIST) continue;
    if (fd < 0)
      throw RunLockError(path + ": cannot create the lock (" + systemErrorText(errno) + ")");
    int failure = writeAllToFd(fd, text);
    if (failure == 0 && ::fsync(fd) != 0 && errno != EINVAL) failure = errno;
    if (::close(fd) != 0 && failure == 0) failure = errno;
    if (failure != 0) {
      ::unlink(record.c_str());
      throw RunLockError(path + ": cannot write the lock (" + systemErrorText(failure) + ")");
    }
    return record;
  }
  throw RunLockError(path + ": cannot create the lock (no free name for its record " +
                     recordPath(path, self, count) + ")");
}

// Makes `record` the lock `path` in one step: link() fails (EEXIST) while a lock exists. A
// failure is checked on the record's link count: over NFS a link whose reply was lost reports
// an error although it was made. 0, or the error.
int linkIntoPlace(const std::string& record, const std::string& path) {
  if (::link(record.c_str(), path.c_str()) == 0) return 0;
  const int error = errno;
  struct stat info {};
  if (::stat(record.c_str(), &info) == 0 && info.st_nlink == 2) return 0;
  return error;
}

std::string busyMessage(const std::string& folder, const std::string& path, const LockHolder& h) {
  return folder + " is in use by " + h.describe() + "; wait for it or remove " + path +
         " if that process is gone";
}

// The lock file's holder; a file that does not parse is re-read for a moment (a driver of an older
// version creates its lock empty and then writes it). nullopt: the file vanished meanwhile.
struct Reading {
  std::string text;
  std::optional<LockHolder> holder;
};
std::optional<Reading> readLock(const std::string& path) {
  Reading r;
  for (int attempt = 0; attempt < 200; ++attempt) {
    std::optional<std::string> text = readIfExists(path);
    if (!text) return std::nullopt;
    r.text = *text;
    r.holder = parseHolder(r.text);
    if (r.holder) return r;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return r;  // still unreadable after 2 s
}

// Removes the records of takers on this host that are gone (killed between writing their record
// and linking it): never a lock, only litter.
void removeRecordsOfGoneTakers(const std::string& folder) {
  std::error_code error;
  for (fs::directory_iterator entry(folder, error), end; !error && entry != end;
       entry.increment(error)) {
    const std::optional<LockHolder> taker = recordTaker(entry->path().filename().string());
    if (taker && !goneReason(*taker).empty()) ::unlink(entry->path().c_str());
  }
}

// Test hook: with PERCEPTFOAM_RUN_LOCK_TEST_PAUSE=FILE in the environment, a taker that has
// written its record and not yet linked it creates FILE and waits while FILE exists (at most 60 s),
// so that a test can kill it there.
void pauseInTheWindowForTests() {
  const char* file = std::getenv("PERCEPTFOAM_RUN_LOCK_TEST_PAUSE");
  if (file == nullptr || *file == 0) return;
  std::ofstream(file) << ::getpid() << "\n";
  for (int k = 0; k < 6000 && fs::exists(file); ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
}

}  // namespace

std::string lockHostName() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0) return "unknown";
  return name;
}

std::string LockHolder::describe() const {
  return "pid " + std::to_string(pid) + " on host " + host + " since " + started + ", command " +
         joined(commandLine);
}

std::string RunLock::lockPath(const std::string& folder) {
  return (fs::path(folder) / kFileName).string();
}

RunLock::RunLock(const std::string& folder, const std::vector<std::string>& commandLine,
                 std::ostream* messages) {
  std::ostream& out = messages ? *messages : std::cerr;
  std::error_code error;
  fs::create_directories(folder, error);
  if (error) throw RunLockError(folder + ": cannot create the folder (" + error.message() + ")");
  const std::string path = lockPath(folder);

  LockHolder self;
  self.pid = long(::getpid());
  self.host = lockHostName();
  self.started = utcNowText();
  self.commandLine = commandLine;
  self.bootId = bootId();
  self.processStart = processStat(self.pid).start;
  const std::string text = holderJson(self).dump() + "\n";

  // The record is written whole under a private name, then linked into place: a lock file is
  // never seen half-written, and a taker killed before the link leaves no lock (only its record,
  // which the next taker removes). The record's name goes in every case; once linked, the same
  // file stays as the lock.
  removeRecordsOfGoneTakers(folder);
  const std::string record = writeRecord(path, self, text);
  struct RemoveRecord {
    const std::string& record;
    ~RemoveRecord() { ::unlink(record.c_str()); }
  } removeRecord{record};
  pauseInTheWindowForTests();

  for (int attempt = 0; attempt < 100; ++attempt) {
    const int linkError = linkIntoPlace(record, path);
    if (linkError == 0) {
      folder_ = folder, path_ = path, text_ = text, ownerPid_ = self.pid;
      return;
    }
    if (linkError != EEXIST)
      throw RunLockError(path + ": cannot create the lock (" + systemErrorText(linkError) + ")");

    const std::optional<Reading> found = readLock(path);
    if (!found) continue;  // released meanwhile: try again
    if (!found->holder) throw RunLockError(unreadableMessage(folder, path, found->text.size()));
    const std::string reason = goneReason(*found->holder);
    if (reason.empty())
      throw RunLockBusy(busyMessage(folder, path, *found->holder), *found->holder);

    // Stale. Move it aside under a name of our own, then check that what we moved is the stale
    // lock we read: another taker may have replaced it in between (then it is put back).
    const std::string aside = path + ".stale." + self.host + "." + std::to_string(self.pid);
    if (::rename(path.c_str(), aside.c_str()) != 0) {
      if (errno == ENOENT) continue;
      throw RunLockError(path + ": cannot move the stale lock aside (" + systemErrorText(errno) +
                         ")");
    }
    const std::optional<std::string> moved = readIfExists(aside);
    if (moved && *moved != found->text) {
      if (::link(aside.c_str(), path.c_str()) != 0 && errno != EEXIST)
        throw RunLockError(path + ": cannot put back the lock of another taker (" +
                           systemErrorText(errno) + ")");
      ::unlink(aside.c_str());
      continue;
    }
    ::unlink(aside.c_str());
    out << "driver: taking over the stale lock " << path << " of " << found->holder->describe()
        << " (" << reason << ")" << std::endl;
  }
  throw RunLockError(path + ": could not take the lock (it kept changing)");
}

RunLock RunLock::waitFor(const std::string& folder, const std::vector<std::string>& commandLine,
                         double timeoutSeconds, std::ostream* messages, double pollSeconds) {
  std::ostream& out = messages ? *messages : std::cerr;
  const auto start = std::chrono::steady_clock::now();
  bool told = false;
  for (;;) {
    try {
      return RunLock(folder, commandLine, messages);
    } catch (const RunLockBusy& busy) {
      const double waited =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (waited >= timeoutSeconds) throw;
      if (!told) {
        out << "driver: waiting for " << folder << " (in use by " << busy.holder().describe() << ")"
            << std::endl;
        told = true;
      }
      std::this_thread::sleep_for(std::chrono::duration<double>(pollSeconds));
    }
  }
}

RunLock::~RunLock() {
  try {
    release();
  } catch (...) {
  }
}

RunLock::RunLock(RunLock&& other) noexcept
    : folder_(std::move(other.folder_)),
      path_(std::move(other.path_)),
      text_(std::move(other.text_)),
      ownerPid_(other.ownerPid_) {
  other.path_.clear();
}

RunLock& RunLock::operator=(RunLock&& other) noexcept {
  if (this != &other) {
    try {
      release();
    } catch (...) {
    }
    folder_ = std::move(other.folder_);
    path_ = std::move(other.path_);
    text_ = std::move(other.text_);
    ownerPid_ = other.ownerPid_;
    other.path_.clear();
  }
  return *this;
}

void RunLock::release() {
  if (path_.empty()) return;
  const std::string path = path_;
  path_.clear();
  // A forked child inherits the object but not the lock; and a file that is no longer ours (a
  // folder replaced meanwhile) stays.
  if (long(::getpid()) != ownerPid_) return;
  const std::optional<std::string> text = readIfExists(path);
  if (text && *text == text_) ::unlink(path.c_str());
}

std::optional<LockHolder> RunLock::holder(const std::string& folder) {
  const std::optional<Reading> found = readLock(lockPath(folder));
  if (!found || !found->holder) return std::nullopt;
  if (!goneReason(*found->holder).empty()) return std::nullopt;
  return found->holder;
}

void RunLock::refuseIfHeld(const std::string& folder) {
  if (const std::optional<LockHolder> h = holder(folder))
    throw RunLockBusy(busyMessage(folder, lockPath(folder), *h), *h);
}

bool RunLock::isLockFile(const std::string& name) { return name.rfind(kFileName, 0) == 0; }

void removeFolderContents(const std::string& folder) {
  fs::create_directories(folder);
  for (const fs::directory_entry& entry : fs::directory_iterator(folder))
    if (!RunLock::isLockFile(entry.path().filename().string())) fs::remove_all(entry.path());
}

}  // namespace perceptfoam
