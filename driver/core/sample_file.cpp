#include "driver/core/sample_file.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "driver/core/file_util.hpp"
#include "driver/core/numbers.hpp"

namespace perceptfoam {
namespace {

namespace fs = std::filesystem;

constexpr int kFixedColumns = 7;  // time agentY obstacleY agentCd agentCl obstacleCd obstacleCl
const char* const kColumnNames[kFixedColumns] = {"time",    "agentY",     "obstacleY", "agentCd",
                                                 "agentCl", "obstacleCd", "obstacleCl"};

[[noreturn]] void failAt(const std::string& path, std::uint64_t line, const std::string& reason) {
  throw SampleFileError(path + ":" + std::to_string(line) + ": " + reason);
}

// Reads a '#' line: the version line is checked, the "nTaps N interval X" line fills the header,
// other comments are skipped.
void parseHeaderLine(std::string_view line, SampleHeader& header, const std::string& path,
                     std::uint64_t lineNumber) {
  std::vector<std::string_view> tokens = splitWhitespace(line.substr(1));
  if (tokens.size() >= 3 && tokens[0] == "perceptfoam" && tokens[1] == "pressure" &&
      tokens[2] == "samples") {
    if (tokens.size() != 4 || tokens[3] != "v1") {
      failAt(path, lineNumber, "unsupported sample-file version (this driver reads v1)");
    }
    return;
  }
  // The header line is the one that starts with "agentPatch"; other comments (such as the tap
  // geometry note, which also mentions nTaps) are free text.
  if (tokens.empty() || tokens[0] != "agentPatch") return;
  SampleHeader parsed;
  for (size_t i = 0; i + 1 < tokens.size(); ++i) {
    std::string_view key = tokens[i], value = tokens[i + 1];
    if (key == "nTaps") {
      std::optional<unsigned long long> n = parseUnsigned(value);
      if (!n || *n < 1 || *n > 100000) {
        failAt(path, lineNumber,
               "nTaps '" + std::string(value) + "' is not an integer in [1, 100000]");
      }
      parsed.nTaps = int(*n);
    } else if (key == "interval") {
      std::optional<double> x = parseDouble(value);
      if (!x || !std::isfinite(*x) || !(*x > 0)) {
        failAt(path, lineNumber, "interval '" + std::string(value) + "' is not a number > 0");
      }
      parsed.interval = *x;
    } else if (key == "agentPatch") {
      parsed.agentPatch = std::string(value);
    } else if (key == "obstaclePatch") {
      parsed.obstaclePatch = std::string(value);
    }
  }
  if (parsed.nTaps == 0 || parsed.interval == 0) {
    failAt(path, lineNumber, "header line needs both 'nTaps N' and 'interval X'");
  }
  header = parsed;
}

// Interprets one complete line; returns a sample for a data line.
std::optional<Sample> parseLine(std::string_view line, SampleHeader& header,
                                const std::string& path, std::uint64_t lineNumber) {
  size_t first = line.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return std::nullopt;
  if (line[first] == '#') {
    parseHeaderLine(line.substr(first), header, path, lineNumber);
    return std::nullopt;
  }
  if (header.nTaps == 0) {
    failAt(path, lineNumber, "data before the header line with nTaps and interval");
  }
  std::vector<std::string_view> fields = splitWhitespace(line);
  size_t expected = size_t(kFixedColumns + header.nTaps);
  if (fields.size() != expected) {
    failAt(path, lineNumber,
           "expected " + std::to_string(expected) +
               " columns (time agentY obstacleY agentCd agentCl obstacleCd obstacleCl p_0 .. p_" +
               std::to_string(header.nTaps - 1) + "), got " + std::to_string(fields.size()));
  }
  double fixed[kFixedColumns];
  Sample sample;
  sample.p.resize(size_t(header.nTaps));
  for (size_t i = 0; i < fields.size(); ++i) {
    std::optional<double> value = parseDouble(fields[i]);
    if (!value) {
      std::string name =
          i < kFixedColumns ? kColumnNames[i] : "p_" + std::to_string(i - kFixedColumns);
      failAt(path, lineNumber,
             "column " + std::to_string(i + 1) + " (" + name + ") '" + std::string(fields[i]) +
                 "' is not a number");
    }
    if (i < kFixedColumns) {
      fixed[i] = *value;
    } else {
      sample.p[i - kFixedColumns] = *value;
    }
  }
  sample.time = fixed[0];
  sample.agentY = fixed[1];
  sample.obstacleY = fixed[2];
  sample.agentCd = fixed[3];
  sample.agentCl = fixed[4];
  sample.obstacleCd = fixed[5];
  sample.obstacleCl = fixed[6];
  double steps = sample.time / header.interval;
  if (!std::isfinite(sample.time) || std::fabs(steps - std::round(steps)) > 1e-6) {
    failAt(path, lineNumber,
           "time " + formatNumber(sample.time) + " is not a multiple of the interval " +
               formatNumber(header.interval));
  }
  return sample;
}

// Parses the complete lines of text (up to the last newline). Returns the bytes consumed.
size_t parseLines(std::string_view text, SampleHeader& header, const std::string& path,
                  std::uint64_t& lineNumber, std::vector<Sample>& out) {
  size_t start = 0;
  while (true) {
    size_t newline = text.find('\n', start);
    if (newline == std::string_view::npos) break;
    ++lineNumber;
    if (auto sample = parseLine(text.substr(start, newline - start), header, path, lineNumber)) {
      out.push_back(std::move(*sample));
    }
    start = newline + 1;
  }
  return start;
}

struct StartFolder {
  double startTime;
  std::string file;
};

// The <startTime>/samples.dat files below dir, oldest start time first.
std::vector<StartFolder> listStartFolders(const std::string& dir) {
  std::vector<StartFolder> folders;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    if (!entry.is_directory(error)) continue;
    std::optional<double> start = parseDouble(entry.path().filename().string());
    if (!start || !std::isfinite(*start)) continue;
    fs::path file = entry.path() / "samples.dat";
    if (fs::is_regular_file(file, error)) folders.push_back({*start, file.string()});
  }
  std::sort(folders.begin(), folders.end(),
            [](const StartFolder& a, const StartFolder& b) { return a.startTime < b.startTime; });
  return folders;
}

bool sameHeader(const SampleHeader& a, const SampleHeader& b) {
  return a.nTaps == b.nTaps && std::fabs(a.interval - b.interval) <= 1e-12 * b.interval;
}

void requireSameHeader(const SampleHeader& expected, const std::string& firstFile,
                       const SampleHeader& found, const std::string& file) {
  if (!sameHeader(expected, found)) {
    throw SampleFileError(file + ": nTaps " + std::to_string(found.nTaps) + " interval " +
                          formatNumber(found.interval) + " differ from nTaps " +
                          std::to_string(expected.nTaps) + " interval " +
                          formatNumber(expected.interval) + " in " + firstFile);
  }
}

}  // namespace

PressureCoefficients pressureCoefficientsFromTaps(const std::vector<double>& p) {
  PressureCoefficients out;
  const double n = double(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double theta = 2 * M_PI * double(i) / n;
    out.cd += p[i] * std::cos(theta);
    out.cl += p[i] * std::sin(theta);
  }
  // (D/2) (2 pi / n) / ((1/2) U^2 D) = 2 pi / n.
  const double weight = n > 0 ? 2 * M_PI / n : 0.0;
  out.cd *= weight, out.cl *= weight;
  return out;
}

long long sampleIndex(double time, double interval) { return std::llround(time / interval); }

SampleFile parseSampleFile(const std::string& path) {
  std::string text;
  try {
    text = readWholeFile(path, "pressure-sample file");
  } catch (const std::runtime_error& error) {
    throw SampleFileError(error.what());
  }
  SampleFile file;
  file.path = path;
  std::uint64_t lineNumber = 0;
  parseLines(text, file.header, path, lineNumber, file.samples);
  if (file.header.nTaps == 0 && lineNumber > 0) {
    throw SampleFileError(path + ": no header line with nTaps and interval");
  }
  return file;
}

std::vector<SampleGap> findSampleGaps(const std::vector<Sample>& samples, double interval) {
  std::vector<SampleGap> gaps;
  for (size_t i = 1; i < samples.size(); ++i) {
    long long before = sampleIndex(samples[i - 1].time, interval);
    long long after = sampleIndex(samples[i].time, interval);
    if (after > before + 1) gaps.push_back({before + 1, after - 1});
  }
  return gaps;
}

MergedSamples readMergedSamples(const std::string& functionObjectDir) {
  std::error_code error;
  if (!fs::is_directory(functionObjectDir, error)) {
    throw SampleFileError(functionObjectDir +
                          ": no such folder (expected the function object's "
                          "postProcessing folder with <startTime>/samples.dat)");
  }
  MergedSamples merged;
  std::map<long long, Sample> byIndex;
  for (const StartFolder& folder : listStartFolders(functionObjectDir)) {
    SampleFile file = parseSampleFile(folder.file);
    if (file.header.nTaps == 0) continue;  // created but nothing written yet
    if (merged.files.empty()) {
      merged.header = file.header;
    } else {
      requireSameHeader(merged.header, merged.files.front(), file.header, folder.file);
    }
    merged.files.push_back(folder.file);
    // Everything after this run's start time belongs to the run that was abandoned.
    long long cut = sampleIndex(folder.startTime, merged.header.interval);
    byIndex.erase(byIndex.upper_bound(cut), byIndex.end());
    for (Sample& sample : file.samples) {
      byIndex[sampleIndex(sample.time, merged.header.interval)] = std::move(sample);
    }
  }
  merged.samples.reserve(byIndex.size());
  for (auto& entry : byIndex) merged.samples.push_back(std::move(entry.second));
  if (!merged.samples.empty()) merged.gaps = findSampleGaps(merged.samples, merged.header.interval);
  return merged;
}

void requireNoSampleGaps(const MergedSamples& merged, const std::string& what) {
  if (merged.gaps.empty()) return;
  std::string message =
      what + ": " + std::to_string(merged.gaps.size()) + " gap(s) in the samples:";
  double interval = merged.header.interval;
  for (size_t i = 0; i < merged.gaps.size() && i < 5; ++i) {
    const SampleGap& gap = merged.gaps[i];
    message += (i ? ", t = " : " t = ") + formatNumber(gridTime(gap.first, interval)) + " .. " +
               formatNumber(gridTime(gap.last, interval)) + " (" +
               std::to_string(gap.last - gap.first + 1) + " missing)";
  }
  if (merged.gaps.size() > 5) message += ", ...";
  throw SampleFileError(message);
}

SampleTail::SampleTail(std::string functionObjectDir) : dir_(std::move(functionObjectDir)) {}

std::vector<Sample> SampleTail::poll() {
  std::vector<Sample> out;
  std::vector<StartFolder> folders = listStartFolders(dir_);
  if (folders.empty()) return out;
  if (!current_) {
    current_ = Folder{folders.front().startTime, folders.front().file};
    offset_ = 0;
    lineNumber_ = 0;
    fileHeader_ = SampleHeader{};
  }
  while (true) {
    // The first folder that starts after the current one, if a restart has happened.
    auto next = std::find_if(folders.begin(), folders.end(), [&](const StartFolder& f) {
      return f.startTime > current_->startTime;
    });
    std::optional<double> nextStart;
    if (next != folders.end()) nextStart = next->startTime;
    readNewLines(*current_, nextStart, out);
    if (next == folders.end()) break;
    current_ = Folder{next->startTime, next->file};
    offset_ = 0;
    lineNumber_ = 0;
    fileHeader_ = SampleHeader{};
  }
  return out;
}

void SampleTail::readNewLines(const Folder& folder, std::optional<double> nextStart,
                              std::vector<Sample>& out) {
  std::ifstream in(folder.file, std::ios::binary);
  if (!in) return;  // removed in between: nothing new
  in.seekg(0, std::ios::end);
  std::uint64_t size = std::uint64_t(in.tellg());
  if (size < offset_) {
    // The file was replaced by a shorter one: a new run from the same start time.
    offset_ = 0;
    lineNumber_ = 0;
    fileHeader_ = SampleHeader{};
  }
  if (size == offset_) return;
  in.seekg(std::streamoff(offset_));
  std::string text(size - offset_, '\0');
  in.read(text.data(), std::streamsize(text.size()));
  text.resize(size_t(in.gcount()));

  std::vector<Sample> fresh;
  offset_ += parseLines(text, fileHeader_, folder.file, lineNumber_, fresh);
  if (fileHeader_.nTaps == 0) return;
  if (header_.nTaps == 0) {
    header_ = fileHeader_;
  } else {
    requireSameHeader(header_, "the earlier samples of " + dir_, fileHeader_, folder.file);
  }
  std::optional<long long> cutoff;
  if (nextStart) cutoff = sampleIndex(*nextStart, header_.interval);
  for (Sample& sample : fresh) {
    long long index = sampleIndex(sample.time, header_.interval);
    if (cutoff && index > *cutoff) continue;           // abandoned by a restart
    if (lastIndex_ && index <= *lastIndex_) continue;  // already returned
    lastIndex_ = index;
    out.push_back(std::move(sample));
  }
}

}  // namespace perceptfoam
