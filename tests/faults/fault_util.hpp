// Helpers of the fault-injection tests: damaging files, a small full file system, running the
// driver binary as a separate process.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "tests/driver/stage_inputs.hpp"
#include "tests/driver/test_util.hpp"
#include "tests/faults/fault_table.hpp"

namespace perceptfoam {
namespace faults {

namespace fs = std::filesystem;

inline bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// ---- Damaging files ----

// A named way of damaging a file, applied to its bytes.
struct Damage {
  std::string name;
  std::function<std::string(const std::string&)> apply;
};

inline std::string overwriteMiddle(const std::string& bytes) {
  std::string out = bytes;
  const size_t at = out.size() / 2;
  const std::string junk = "\x01#\xff garbage \x7f";
  for (size_t i = 0; i < junk.size() && at + i < out.size(); ++i) out[at + i] = junk[i];
  return out;
}

// Replaces one digit (the first one at or after the middle that is followed by another digit) by
// another digit: the file still parses, one number differs.
inline std::string changeOneDigit(const std::string& bytes) {
  std::string out = bytes;
  for (size_t i = out.size() / 2; i + 1 < out.size(); ++i)
    if (std::isdigit(static_cast<unsigned char>(out[i])) &&
        std::isdigit(static_cast<unsigned char>(out[i + 1]))) {
      out[i] = out[i] == '7' ? '3' : '7';
      return out;
    }
  return out;
}

// The ways every text file (JSON) is damaged in these tests.
inline std::vector<Damage> textDamages() {
  return {
      {"truncated to half", [](const std::string& b) { return b.substr(0, b.size() / 2); }},
      {"last character cut",
       [](const std::string& b) {
         size_t end = b.size();
         while (end > 0 && std::isspace(static_cast<unsigned char>(b[end - 1]))) --end;
         return b.substr(0, end > 0 ? end - 1 : 0);
       }},
      {"emptied", [](const std::string&) { return std::string(); }},
      {"garbage in the middle", overwriteMiddle},
      {"one digit changed", changeOneDigit},
  };
}

inline void damageFile(const std::string& path, const Damage& damage) {
  writeText(path, damage.apply(readText(path)));
}

// Copies a folder tree (a run stopped as if killed, to damage one copy per case).
inline void copyTree(const std::string& from, const std::string& to) {
  fs::remove_all(to);
  fs::copy(from, to, fs::copy_options::recursive);
}

// ---- A small file system that fills up ----

// A tmpfs of `bytes` mounted on a fresh folder (the tests run as root); unmounted at the end.
class SmallDisk {
 public:
  explicit SmallDisk(size_t bytes) {
    const std::string options = "size=" + std::to_string(bytes);
    if (::mount("tmpfs", folder_.path().c_str(), "tmpfs", 0, options.c_str()) != 0)
      error_ = std::string("cannot mount a tmpfs (") + std::strerror(errno) + ")";
    else
      mounted_ = true;
  }
  ~SmallDisk() {
    if (mounted_) ::umount2(folder_.path().c_str(), MNT_DETACH);
  }
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;

  bool mounted() const { return mounted_; }
  const std::string& error() const { return error_; }
  const std::string& path() const { return folder_.path(); }
  std::string file(const std::string& name) const { return folder_.file(name); }

  // Writes a filler file until the disk is full, then gives back `leave` bytes of it.
  void fill(size_t leave = 0) {
    const std::string filler = file(".filler");
    const int fd = ::open(filler.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd < 0) return;
    const std::vector<char> block(16384, 'x');
    for (;;) {
      if (::write(fd, block.data(), block.size()) <= 0) break;
    }
    // Byte-sized tail: fill the last partial pages too.
    for (;;) {
      if (::write(fd, block.data(), 1) <= 0) break;
    }
    struct stat s {};
    if (leave > 0 && ::fstat(fd, &s) == 0 && s.st_size > off_t(leave)) {
      if (::ftruncate(fd, s.st_size - off_t(leave)) != 0) {
      }
    }
    ::close(fd);
  }
  void unfill() { fs::remove(file(".filler")); }

 private:
  TempFolder folder_;
  bool mounted_ = false;
  std::string error_;
};

// ---- The driver binary as a separate process ----

struct Launched {
  pid_t pid = -1;
  std::string output;  // file with its stdout and stderr
};

// Starts `build/driver/driver args...` in the background, stdout and stderr into `output`.
inline Launched launchDriver(const std::vector<std::string>& args, const std::string& output) {
  Launched l;
  l.output = output;
  l.pid = ::fork();
  if (l.pid == 0) {
    const int fd = ::open(output.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::close(fd);
    }
    std::vector<std::string> all{PERCEPTFOAM_DRIVER_BINARY};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return l;
}

// Waits for it; its exit code (128 + signal when killed), -1 on timeout (then it is killed).
inline int waitDriver(const Launched& l, double timeoutSeconds = 120) {
  const auto start = std::chrono::steady_clock::now();
  for (;;) {
    int status = 0;
    const pid_t r = ::waitpid(l.pid, &status, WNOHANG);
    if (r == l.pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    if (r < 0) return -1;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >
        timeoutSeconds) {
      ::kill(l.pid, SIGKILL);
      ::waitpid(l.pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

struct DriverResult {
  int exitCode = -1;
  std::string output;
};

inline DriverResult runDriver(const std::vector<std::string>& args, const std::string& output,
                              double timeoutSeconds = 120) {
  const Launched l = launchDriver(args, output);
  DriverResult r;
  r.exitCode = waitDriver(l, timeoutSeconds);
  r.output = readText(output);
  return r;
}

// Polls until `condition` holds (true) or `timeoutSeconds` pass (false).
inline bool waitUntil(const std::function<bool()>& condition, double timeoutSeconds) {
  const auto start = std::chrono::steady_clock::now();
  while (!condition()) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >
        timeoutSeconds)
      return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

// Every regular file under `folder` (relative path -> contents), for "nothing changed" checks.
inline std::vector<std::pair<std::string, std::string>> snapshotFiles(const std::string& folder) {
  std::vector<std::pair<std::string, std::string>> files;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(folder))
    if (e.is_regular_file())
      files.emplace_back(fs::relative(e.path(), folder).string(), readText(e.path().string()));
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace faults
}  // namespace perceptfoam
