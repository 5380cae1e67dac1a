// What pretrain, perceive and rl read for the learning module: data sets as pressure series, and
// batches of neighbouring windows in a resumable shuffled order (learning/ itself knows nothing
// about HDF5 or the driver).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/core/numbers.hpp"
#include "driver/core/run_files.hpp"
#include "learning/rng.h"
#include "learning/tensor.h"

namespace perceptfoam {

// ---- Data ----

// A data set as the learning module wants it: pressures (taps, frames), column j = sample j.
struct Series {
  std::string path;
  std::string name;  // file stem, e.g. "test1"
  learning::Mat<float> p;
  std::vector<double> time;
  std::vector<double> obstacleY;
  std::vector<double> obstacleCl;  // the obstacle's lift: the phase of its shedding
  std::vector<double> agentCd;
  double sampleInterval = 0;
  nlohmann::json manifest;
  int frames() const { return static_cast<int>(p.cols()); }
};

// Reads a data file for a network of `taps` inputs (0: any number, the network is made to fit).
// Throws TrainingError naming the file when it is missing, unreadable, has another number of
// taps, fewer than 2 samples, non-finite values, or uneven sample times.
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

}  // namespace perceptfoam
