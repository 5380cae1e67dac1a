#include "driver/core/training_common.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "driver/core/dataset.hpp"
#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/process.hpp"

namespace perceptfoam {

using nlohmann::json;

// ---- Configs ----

FieldReader::FieldReader(const json& object, const std::vector<TrainingField>& fields,
                         std::string source)
    : object_(object), fields_(fields), source_(std::move(source)) {
  if (!object_.is_object()) fail("the config must be a JSON object");
  for (auto it = object_.begin(); it != object_.end(); ++it) {
    bool known = false;
    for (const TrainingField& f : fields_) known = known || f.name == it.key();
    if (known) continue;
    std::string allowed;
    for (const TrainingField& f : fields_) allowed += (allowed.empty() ? "" : ", ") + f.name;
    fail("unknown field '" + it.key() + "' (allowed: " + allowed + ")");
  }
}

void FieldReader::fail(const std::string& message) const {
  throw TrainingError(source_ + ": " + message);
}

void FieldReader::requireMultiple(const char* name, int value, const char* divisorName,
                                  int divisor) const {
  if (divisor != 0 && value % divisor == 0) return;
  fail(std::string("field '") + name + "' = " + std::to_string(value) + " must be a multiple of '" +
       divisorName + "' = " + std::to_string(divisor));
}

const json* FieldReader::find(const char* name) const {
  auto it = object_.find(name);
  return it == object_.end() ? nullptr : &*it;
}

const TrainingField& FieldReader::spec(const char* name) const {
  for (const TrainingField& f : fields_)
    if (f.name == name) return f;
  throw std::logic_error(std::string("config field '") + name + "' is not in the field table");
}

namespace {
double integerValue(const json& v) {
  return v.is_number_unsigned() ? double(v.get<std::uint64_t>()) : double(v.get<std::int64_t>());
}
}  // namespace

void FieldReader::integer(const char* name, int& out) const {
  const json* v = find(name);
  if (!v) return;
  if (!v->is_number_integer()) fail(std::string("field '") + name + "' must be an integer");
  const double x = integerValue(*v);
  if (!spec(name).range.contains(x))
    fail(std::string("field '") + name + "' = " + formatNumber(x) + " is out of range " +
         spec(name).range.text());
  out = int(x);
}

void FieldReader::seed(const char* name, std::uint64_t& out) const {
  const json* v = find(name);
  if (!v) return;
  if (!v->is_number_integer()) fail(std::string("field '") + name + "' must be an integer");
  if (!v->is_number_unsigned())
    fail(std::string("field '") + name + "' = " + v->dump() + " is out of range (integer >= 0)");
  out = v->get<std::uint64_t>();
}

void FieldReader::number(const char* name, double& out) const {
  const json* v = find(name);
  if (!v) return;
  if (!v->is_number()) fail(std::string("field '") + name + "' must be a number");
  const double x = v->get<double>();
  if (!spec(name).range.contains(x))
    fail(std::string("field '") + name + "' = " + formatNumber(x) + " is out of range " +
         spec(name).range.text());
  out = x;
}

void FieldReader::boolean(const char* name, bool& out) const {
  const json* v = find(name);
  if (!v) return;
  if (!v->is_boolean()) fail(std::string("field '") + name + "' must be true or false");
  out = v->get<bool>();
}

void FieldReader::choice(const char* name, std::string& out) const {
  const json* v = find(name);
  if (!v) return;
  const TrainingField& f = spec(name);
  std::string allowed;
  for (const std::string& c : f.choices) allowed += (allowed.empty() ? "" : ", ") + c;
  if (v->is_string())
    for (const std::string& c : f.choices)
      if (c == v->get<std::string>()) {
        out = c;
        return;
      }
  fail(std::string("field '") + name + "' = " + v->dump() + " is not allowed (one of: " + allowed +
       ")");
}

void FieldReader::intList(const char* name, std::vector<int>& out) const {
  const json* v = find(name);
  if (!v) return;
  if (!v->is_array() || v->empty())
    fail(std::string("field '") + name + "' must be a non-empty array of integers");
  std::vector<int> values;
  for (size_t i = 0; i < v->size(); ++i) {
    const json& item = (*v)[i];
    const std::string itemName = std::string(name) + "[" + std::to_string(i) + "]";
    if (!item.is_number_integer()) fail("field '" + itemName + "' must be an integer");
    const double x = integerValue(item);
    if (!spec(name).range.contains(x))
      fail("field '" + itemName + "' = " + formatNumber(x) + " is out of range " +
           spec(name).range.text());
    values.push_back(int(x));
  }
  out = values;
}

std::string fieldTable(const std::vector<TrainingField>& fields, const json& defaults) {
  std::ostringstream out;
  for (const TrainingField& f : fields) {
    std::string allowed;
    switch (f.kind) {
      case FieldKind::Bool:
        allowed = "true or false";
        break;
      case FieldKind::Seed:
        allowed = "integer >= 0";
        break;
      case FieldKind::Choice:
        for (const std::string& c : f.choices) allowed += (allowed.empty() ? "" : ", ") + c;
        allowed = "one of: " + allowed;
        break;
      case FieldKind::IntList:
        allowed = "integers, each in " + f.range.text();
        break;
      default:
        allowed = f.range.text();
    }
    out << f.name << " (default " << (defaults.contains(f.name) ? defaults[f.name].dump() : "?")
        << "; " << allowed << ")\n    " << f.meaning << "\n";
  }
  return out.str();
}

json readConfigObject(const std::string& path) {
  try {
    return readJsonFile(path);
  } catch (const std::exception& e) {
    throw TrainingError(e.what());
  }
}

// ---- Data ----

Series loadSeries(const std::string& path, int taps) {
  if (!std::filesystem::exists(path)) throw TrainingError(path + ": data set not found");
  DataSet data;
  try {
    data = readDataSet(path);
  } catch (const std::exception& e) {
    throw TrainingError(e.what());
  }
  const auto fail = [&](const std::string& message) { throw TrainingError(path + ": " + message); };
  if (data.nTaps != static_cast<size_t>(taps))
    fail("pressure 'p' has " + std::to_string(data.nTaps) + " taps per sample, the network needs " +
         std::to_string(taps));
  if (data.size() < 2) fail("has " + std::to_string(data.size()) + " samples, needs at least 2");
  Series s;
  s.path = path;
  s.name = std::filesystem::path(path).stem().string();
  s.time = data.time;
  s.obstacleY = data.obstacleY;
  s.manifest = data.manifest;
  const auto n = static_cast<Eigen::Index>(data.size());
  // Row-major (samples, taps) is column-major (taps, samples): the same memory.
  s.p = Eigen::Map<const learning::Mat<float>>(data.p.data(), taps, n);
  if (!s.p.allFinite()) fail("pressure 'p' has non-finite values");
  s.sampleInterval = (s.time.back() - s.time.front()) / double(n - 1);
  if (!(s.sampleInterval > 0)) fail("times do not increase");
  for (Eigen::Index i = 1; i < n; ++i) {
    const double dt = s.time[size_t(i)] - s.time[size_t(i - 1)];
    if (std::abs(dt - s.sampleInterval) > 1e-3 * s.sampleInterval)
      fail("uneven sample times: " + formatNumber(s.time[size_t(i - 1)]) + " then " +
           formatNumber(s.time[size_t(i)]) + " (mean interval " + formatNumber(s.sampleInterval) +
           ")");
  }
  return s;
}

std::uint64_t fingerprint(const Series& series) {
  std::uint64_t h = 1469598103934665603ULL;
  const auto mix = [&h](const void* data, size_t bytes) {
    const auto* b = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < bytes; ++i) h = (h ^ b[i]) * 1099511628211ULL;
  };
  mix(series.p.data(), sizeof(float) * size_t(series.p.size()));
  mix(series.obstacleY.data(), sizeof(double) * series.obstacleY.size());
  return h;
}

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

// ---- Batches ----

BatchSchedule::BatchSchedule(int first, int last, int chunkLength, int chunks)
    : first_(first), last_(last), chunkLength_(chunkLength), chunks_(chunks) {
  if (last < first) throw std::invalid_argument("BatchSchedule: no window starts");
  if (chunkLength < 1 || chunks < 1) throw std::invalid_argument("BatchSchedule: empty chunks");
}

int BatchSchedule::batchesPerEpoch() const {
  const int n = last_ - first_ + 1;
  const int fitting = n / chunkLength_;  // with offset 0; an offset may cost one
  return std::max(1, fitting / chunks_);
}

void BatchSchedule::newEpoch(learning::Rng& rng) {
  ++epoch_;
  const int n = last_ - first_ + 1;
  order_.clear();
  nextBatch_ = 0;
  if (n < chunkLength_) {  // not one chunk fits: every start in one batch
    std::vector<int> all;
    for (int s = first_; s <= last_; ++s) all.push_back(s);
    order_.push_back(all);
    return;
  }
  const int offset = static_cast<int>(rng.below(uint64_t(chunkLength_)));
  std::vector<int> chunkStarts;
  for (int s = first_ + offset; s + chunkLength_ - 1 <= last_; s += chunkLength_)
    chunkStarts.push_back(s);
  if (chunkStarts.empty()) chunkStarts.push_back(first_);
  for (size_t i = chunkStarts.size(); i > 1; --i)  // Fisher-Yates
    std::swap(chunkStarts[i - 1], chunkStarts[size_t(rng.below(i))]);
  const size_t groups = std::max<size_t>(1, chunkStarts.size() / size_t(chunks_));
  const size_t perGroup = chunkStarts.size() < size_t(chunks_) ? chunkStarts.size() : chunks_;
  for (size_t g = 0; g < groups; ++g) {
    std::vector<int> starts;
    for (size_t c = 0; c < perGroup; ++c)
      for (int k = 0; k < chunkLength_; ++k) starts.push_back(chunkStarts[g * perGroup + c] + k);
    order_.push_back(starts);
  }
}

std::vector<int> BatchSchedule::next(learning::Rng& rng) {
  if (nextBatch_ >= order_.size()) newEpoch(rng);
  return order_[nextBatch_++];
}

json BatchSchedule::toJson() const {
  return {{"first", first_},   {"last", last_},   {"chunkLength", chunkLength_},
          {"chunks", chunks_}, {"epoch", epoch_}, {"nextBatch", nextBatch_},
          {"order", order_}};
}

void BatchSchedule::fromJson(const json& j) {
  first_ = j.at("first").get<int>();
  last_ = j.at("last").get<int>();
  chunkLength_ = j.at("chunkLength").get<int>();
  chunks_ = j.at("chunks").get<int>();
  epoch_ = j.at("epoch").get<int>();
  nextBatch_ = j.at("nextBatch").get<size_t>();
  order_ = j.at("order").get<std::vector<std::vector<int>>>();
}

std::vector<int> evenlySpaced(int first, int last, int count) {
  std::vector<int> out;
  const int n = last - first + 1;
  if (n <= 0 || count <= 0) return out;
  if (count >= n) {
    for (int s = first; s <= last; ++s) out.push_back(s);
    return out;
  }
  for (int i = 0; i < count; ++i)
    out.push_back(first + static_cast<int>((static_cast<long long>(i) * (n - 1)) /
                                           (count - 1 > 0 ? count - 1 : 1)));
  return out;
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
