#include "driver/core/run_files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/process.hpp"

namespace perceptfoam {

using nlohmann::json;

// ---- Checkpoints ----

namespace {
const char* const kChecksumField = "checksum";
}  // namespace

std::string checkpointChecksum(const json& checkpoint) {
  json body = checkpoint;
  if (body.is_object()) body.erase(kChecksumField);
  const std::string text = body.dump();
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : text) h = (h ^ c) * 1099511628211ULL;
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

void writeCheckpointFile(const std::string& path, const std::string& previous, json checkpoint) {
  checkpoint[kChecksumField] = checkpointChecksum(checkpoint);
  try {
    writeFileRotating(path, previous, checkpoint.dump());
  } catch (const std::exception& e) {
    throw TrainingError(e.what());
  }
}

json readCheckpointFile(const std::string& path, const std::string& format) {
  json j;
  try {
    j = readJsonFile(path);
  } catch (const std::exception& e) {
    throw TrainingError(e.what());
  }
  if (!j.is_object() || j.value("format", "") != format)
    throw TrainingError(path + ": not a " + format + " file");
  if (j.contains(kChecksumField)) {
    const json& stored = j.at(kChecksumField);
    if (!stored.is_string() || stored.get<std::string>() != checkpointChecksum(j))
      throw TrainingError(path + ": checksum mismatch (the file is damaged)");
  }
  return j;
}

json loadCheckpointWithFallback(const std::string& path, const std::string& previous,
                                const std::string& format, const std::string& stage,
                                std::ostream& progress, std::string& used) {
  std::string newestError;
  try {
    json j = readCheckpointFile(path, format);
    used = path;
    return j;
  } catch (const TrainingError& e) {
    newestError = e.what();
  }
  if (!std::filesystem::exists(previous)) throw TrainingError(newestError);
  json j;
  try {
    j = readCheckpointFile(previous, format);
  } catch (const TrainingError& e) {
    throw TrainingError(newestError + "; and the previous checkpoint: " + e.what());
  }
  std::string aside;
  if (std::filesystem::exists(path)) {
    aside = path + ".damaged";
    std::error_code error;
    std::filesystem::rename(path, aside, error);
    if (error) aside.clear();
  }
  progress << stage << ": " << newestError << "; using the previous checkpoint " << previous
           << (aside.empty() ? std::string() : " (the damaged file is kept as " + aside + ")")
           << std::endl;
  used = previous;
  return j;
}

// ---- Logs, progress ----

void appendJsonLine(const std::string& path, const json& line) {
  // One write of the whole line; on failure (disk full) the file is cut back to its old length,
  // so a log never ends in a partial line that a later append would glue onto.
  const std::string text = line.dump() + "\n";
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0)
    throw TrainingError(path + ": cannot append a log line (" + systemErrorText(errno) + ")");
  struct stat before {};
  const bool sized = ::fstat(fd, &before) == 0;
  int failure = writeAllToFd(fd, text);
  if (failure != 0 && sized && ::ftruncate(fd, before.st_size) != 0) {
    // nothing more to do: the reader drops a broken last line
  }
  if (::close(fd) != 0 && failure == 0) failure = errno;
  if (failure != 0)
    throw TrainingError(path + ": cannot append a log line (" + systemErrorText(failure) + ")");
}

std::vector<json> readJsonLines(const std::string& path) {
  std::vector<json> lines;
  std::ifstream in(path, std::ios::binary);
  std::string text;
  size_t number = 0;
  while (std::getline(in, text)) {
    ++number;
    if (text.empty()) continue;
    try {
      lines.push_back(json::parse(text));
    } catch (const json::exception&) {
      // A line cut short by a kill is the only one that can be broken: it is the last.
      if (in.peek() != EOF)
        throw TrainingError(path + ":" + std::to_string(number) + ": not valid JSON");
    }
  }
  return lines;
}

std::string formatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long long s = std::llround(seconds);
  char text[64];
  if (s >= 3600)
    std::snprintf(text, sizeof text, "%lldh%02lldm", s / 3600, (s / 60) % 60);
  else if (s >= 60)
    std::snprintf(text, sizeof text, "%lldm%02llds", s / 60, s % 60);
  else
    std::snprintf(text, sizeof text, "%llds", s);
  return text;
}

std::string runPlotScript(const std::string& script, const std::vector<std::string>& args) {
  const char* env = std::getenv("PERCEPTFOAM_PYTHON");
  const std::string python = env && *env ? env : "/usr/bin/python3";
  const std::string scriptPath = std::string(PERCEPTFOAM_SOURCE_DIR) + "/tools/" + script;
  if (!std::filesystem::exists(scriptPath)) return scriptPath + " not found";
  std::vector<std::string> argv{python, scriptPath};
  argv.insert(argv.end(), args.begin(), args.end());
  const std::string log = (std::filesystem::temp_directory_path() /
                           ("perceptfoam_plot_" + std::to_string(::getpid()) + ".log"))
                              .string();
  try {
    ChildProcess child = ChildProcess::start(argv, "", {{"MPLBACKEND", "Agg"}}, log);
    const auto status = child.waitFor(300);
    if (!status) {
      child.terminate(1);
      std::filesystem::remove(log);
      return script + " ran longer than 300 s";
    }
    std::string reason;
    if (!status->succeeded())
      reason = script + " " + status->describe() + ": " + tailOfFile(log, 3);
    std::filesystem::remove(log);
    return reason;
  } catch (const std::exception& e) {
    return e.what();
  }
}

double meanOf(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / double(v.size());
}
double spreadOf(const std::vector<double>& v) {
  if (v.size() < 2) return 0;
  const double m = meanOf(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / double(v.size() - 1));
}

}  // namespace perceptfoam
