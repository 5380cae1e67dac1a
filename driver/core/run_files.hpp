// The files of a run folder that every stage writes the same way: JSON-line logs, checksummed
// checkpoints rotated with a fallback to the previous one, the figure scripts, and the clock.
// No learning and no OpenFOAM here: stages/ and fluid/ both use it.
#pragma once

#include <chrono>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace perceptfoam {

class TrainingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// ---- Logs, progress ----

// Appends one JSON line and flushes; throws TrainingError naming the file on failure.
void appendJsonLine(const std::string& path, const nlohmann::json& line);
// The lines of a JSONL file (missing file: none), each parsed.
std::vector<nlohmann::json> readJsonLines(const std::string& path);

// ---- Checkpoints ----

// A checkpoint file carries "checksum": the FNV-1a 64 hash (16 hex digits) of its JSON text
// without that field, so a file damaged in a way that still parses (a changed digit) is refused
// like a truncated one.
std::string checkpointChecksum(const nlohmann::json& checkpoint);

// Adds the checksum and writes `checkpoint` with writeFileRotating: an existing `path` becomes
// `previous` only once the new file is completely on disk. Throws TrainingError naming the file
// (e.g. "...checkpoint.json.tmp: write failed (No space left on device)").
void writeCheckpointFile(const std::string& path, const std::string& previous,
                         nlohmann::json checkpoint);

// Reads a checkpoint and checks it. TrainingError "<path>: cannot open ...", "<path>: not valid
// JSON: ...", "<path>: not a <format> file" or "<path>: checksum mismatch (the file is damaged)".
// A file without a checksum (written before checksums) is accepted.
nlohmann::json readCheckpointFile(const std::string& path, const std::string& format);

// What a resume reads: `path`, or when that is unreadable `previous`, saying so on `progress`
// ("<stage>: <error>; using the previous checkpoint <previous>") and moving the damaged `path`
// aside to `<path>.damaged` (kept for inspection, and so that the next rotation cannot replace the
// good previous file with it). Throws TrainingError with both errors when neither is readable.
// `used` receives the file that was read.
nlohmann::json loadCheckpointWithFallback(const std::string& path, const std::string& previous,
                                          const std::string& format, const std::string& stage,
                                          std::ostream& progress, std::string& used);

// ---- Statistics over seeds and runs ----

// Mean (0 for none) and sample standard deviation (0 for fewer than two values).
double meanOf(const std::vector<double>& v);
double spreadOf(const std::vector<double>& v);

// "1h02m", "3m05s", "12s".
std::string formatDuration(double seconds);

class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

// Runs /usr/bin/python3 (or $PERCEPTFOAM_PYTHON) on tools/<script> with `args`; returns "" on
// success, else a one-line reason (callers warn: a missing matplotlib must not fail a run).
std::string runPlotScript(const std::string& script, const std::vector<std::string>& args);

}  // namespace perceptfoam
