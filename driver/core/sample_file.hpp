// The pressure-sample files of docs/formats.md (solver -> driver):
//   <case>/postProcessing/<name>/<startTime>/samples.dat
//
//   # perceptfoam pressure samples v1
//   # agentPatch agent obstaclePatch obstacle nTaps 200 interval 0.1
//   # columns: time agentY obstacleY agentCd agentCl obstacleCd obstacleCl p_0 ... p_199
//   0.1 0 0 1.234 0.001 1.456 0.0002 0.98 ...
//
// The solver flushes one line per sample, so a reader may see a last line that is only partly
// written: it is ignored until its newline arrives. A restarted run writes a new <startTime>
// folder; the samples of all folders are merged by sample index round(time / interval).
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace perceptfoam {

class SampleFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One sample line. The obstacle columns are NaN in a single-cylinder case.
struct Sample {
  double time = 0;
  double agentY = 0;
  double obstacleY = 0;
  double agentCd = 0;
  double agentCl = 0;
  double obstacleCd = 0;
  double obstacleCl = 0;
  std::vector<double> p;  // nTaps kinematic pressures, tap i at 2 pi i / nTaps
};

struct SampleHeader {
  int nTaps = 0;  // 0 until the header line with nTaps/interval has been read
  double interval = 0;
  std::string agentPatch;
  std::string obstaclePatch;  // empty for a single-cylinder case
};

struct SampleFile {
  std::string path;
  SampleHeader header;
  std::vector<Sample> samples;  // in file order
};

// The pressure part of the agent's force coefficients, integrated from its taps: tap i at
// theta_i = 2 pi i / n counter-clockwise from the upstream stagnation point lies at
// (-cos theta_i, -sin theta_i) D/2 from the centre, so per unit span
//   (Cd_p, Cl_p) = sum_i p_i (cos theta_i, sin theta_i) (D/2) (2 pi / n) / ((1/2) U^2 D)
// with U = D = 1. Within 0.05% of OpenFOAM's own pressure force on the small mesh
// (tests/solver/solver_test.cpp, TapPressuresIntegrateToOpenFoamsPressureForce); the samples'
// agentCd / agentCl are the total, wall shear included.
struct PressureCoefficients {
  double cd = 0, cl = 0;
};
PressureCoefficients pressureCoefficientsFromTaps(const std::vector<double>& p);

// round(time / interval): the key samples are merged and checked by.
long long sampleIndex(double time, double interval);

// Reads one samples.dat. Throws SampleFileError "file:line: reason" for a malformed line (wrong
// column count, a value that is not a number, a time that is not a multiple of the interval, data
// before the header) and "file: reason" for a missing file or a file without the header line.
SampleFile parseSampleFile(const std::string& path);

// A run of missing samples: indices first..last (inclusive), times first*interval..last*interval.
struct SampleGap {
  long long first = 0;
  long long last = 0;
};

struct MergedSamples {
  SampleHeader header;
  std::vector<Sample> samples;     // sorted by time, one per index
  std::vector<std::string> files;  // the samples.dat files read, oldest start time first
  std::vector<SampleGap> gaps;     // missing indices between the first and the last sample
};

// Merges every <startTime>/samples.dat below `functionObjectDir` (e.g.
// <case>/postProcessing/pressureTaps). Folders are taken in order of their numeric start time;
// a folder starting at S replaces every earlier sample with index > round(S / interval) (those
// come from the run that was abandoned at the restart) and any earlier sample with the same
// index. The result is sorted and has no duplicates; `gaps` lists what is missing. All files must
// agree on nTaps and interval. A folder without any samples.dat gives an empty result (nTaps 0).
MergedSamples readMergedSamples(const std::string& functionObjectDir);

// The gaps in a sorted, duplicate-free sample list.
std::vector<SampleGap> findSampleGaps(const std::vector<Sample>& samples, double interval);

// Throws SampleFileError "<what>: N gap(s) in the samples: t = 5.1 .. 5.3 (3 missing), ..."
// when `merged.gaps` is not empty.
void requireNoSampleGaps(const MergedSamples& merged, const std::string& what);

// Follows a running (and possibly restarted) solver's samples: each poll() returns the complete
// samples that appeared since the previous call, in time order, each index at most once.
//  - Before the first samples.dat exists, poll() returns nothing.
//  - When a newer <startTime> folder appears (a restart), the rest of the current file up to the
//    new start time is read, then the tail follows the new file. Samples with an index already
//    returned are skipped (a restart from an earlier write time recomputes them), so callers see
//    one continuous series.
//  - A file that shrinks (replaced by a new run from the same start time) is read again from the
//    beginning, with the same skipping.
class SampleTail {
 public:
  explicit SampleTail(std::string functionObjectDir);

  std::vector<Sample> poll();

  // Header of the file being followed (nTaps 0 until it has been read).
  const SampleHeader& header() const { return header_; }
  // Index of the last sample returned, if any.
  std::optional<long long> lastIndex() const { return lastIndex_; }

 private:
  struct Folder {
    double startTime;
    std::string file;
  };
  // Reads the complete lines added to `folder`'s file since the last call; samples after
  // `nextStart` (the start time of a newer folder, if any) are dropped.
  void readNewLines(const Folder& folder, std::optional<double> nextStart,
                    std::vector<Sample>& out);

  std::string dir_;
  std::optional<Folder> current_;
  std::uint64_t offset_ = 0;      // bytes of complete lines of the current file already read
  std::uint64_t lineNumber_ = 0;  // lines of the current file already read
  SampleHeader header_;
  SampleHeader fileHeader_;  // header of the current file as far as it has been read
  std::optional<long long> lastIndex_;
};

}  // namespace perceptfoam
