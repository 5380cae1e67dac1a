// Pieces shared by `driver pretrain` and `driver perceive`: range-checked JSON configs, data sets
// as pressure series for the learning module, batches of neighbouring windows in a resumable
// shuffled order, JSONL logs and progress lines. The learning module and the data files meet here
// (learning/ itself knows nothing about HDF5 or the driver).
#pragma once

#include <chrono>
#include <cstdint>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "driver/core/numbers.hpp"
#include "learning/rng.h"
#include "learning/tensor.h"

namespace perceptfoam {

class TrainingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// ---- Configs ----

enum class FieldKind { Integer, Seed, Number, Bool, Choice, IntList };

// One row of a config's field table: the parser enforces what --help-config prints.
struct TrainingField {
  std::string name;
  FieldKind kind;
  Interval range;                    // Integer, Number, IntList elements
  std::vector<std::string> choices;  // Choice
  std::string meaning;
};

// Reads the fields of one flat JSON object; every error names the source file and the field,
// e.g. "pretrain.json: field 'window' = 0 is out of range [2, 100000]". Unknown fields are
// errors (listing the allowed ones).
class FieldReader {
 public:
  FieldReader(const nlohmann::json& object, const std::vector<TrainingField>& fields,
              std::string source);
  void integer(const char* name, int& out) const;
  void seed(const char* name, std::uint64_t& out) const;
  void number(const char* name, double& out) const;
  void boolean(const char* name, bool& out) const;
  void choice(const char* name, std::string& out) const;
  void intList(const char* name, std::vector<int>& out) const;
  // Cross-field rule: fails with "field 'a' = 7 must be a multiple of 'b' = 2" unless b | a.
  void requireMultiple(const char* name, int value, const char* divisorName, int divisor) const;
  [[noreturn]] void fail(const std::string& message) const;

 private:
  const nlohmann::json* find(const char* name) const;
  const TrainingField& spec(const char* name) const;
  const nlohmann::json& object_;
  const std::vector<TrainingField>& fields_;
  std::string source_;
};

// The table printed by --help-config: name, default (from `defaults`), allowed values, meaning.
std::string fieldTable(const std::vector<TrainingField>& fields, const nlohmann::json& defaults);

// A config file's JSON object ("<path>: cannot open ..." / "<path>: not valid JSON: ...").
nlohmann::json readConfigObject(const std::string& path);

// ---- Data ----

// A data set as the learning module wants it: pressures (taps, frames), column j = sample j.
struct Series {
  std::string path;
  std::string name;  // file stem, e.g. "test1"
  learning::Mat<float> p;
  std::vector<double> time;
  std::vector<double> obstacleY;
  double sampleInterval = 0;
  nlohmann::json manifest;
  int frames() const { return static_cast<int>(p.cols()); }
};

// Reads a data file for a network of `taps` inputs. Throws TrainingError naming the file when it
// is missing, unreadable, has another number of taps, fewer than 2 samples, non-finite values, or
// uneven sample times.
Series loadSeries(const std::string& path, int taps);

// FNV-1a hash of the pressures and obstacle positions (checkpoints check they resume on the same
// data).
std::uint64_t fingerprint(const Series& series);

// ---- Batches ----

// Batches of `chunks` runs of `chunkLength` neighbouring windows (consecutive start frames), over
// the window starts [first, last]. An epoch: a random offset in [0, chunkLength), the chunks that
// fit after it, shuffled, grouped `chunks` at a time (a last incomplete group is dropped; when
// fewer chunks than `chunks` fit, one batch holds all of them; when not even one chunk fits, one
// batch holds every start). The whole state serialises, so a resumed run draws the same batches.
class BatchSchedule {
 public:
  BatchSchedule() = default;
  BatchSchedule(int first, int last, int chunkLength, int chunks);

  // Start frames of the next batch's windows; starts a new epoch (drawing from rng) when needed.
  std::vector<int> next(learning::Rng& rng);
  int epoch() const { return epoch_; }  // 1-based once the first batch has been drawn
  int batchesPerEpoch() const;

  nlohmann::json toJson() const;
  void fromJson(const nlohmann::json& j);

 private:
  void newEpoch(learning::Rng& rng);
  int first_ = 0, last_ = -1, chunkLength_ = 1, chunks_ = 1;
  int epoch_ = 0;
  std::vector<std::vector<int>> order_;  // this epoch's batches (start frames)
  std::size_t nextBatch_ = 0;
};

// Evenly spaced starts in [first, last], at most `count` of them (all when count >= the range).
std::vector<int> evenlySpaced(int first, int last, int count);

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
