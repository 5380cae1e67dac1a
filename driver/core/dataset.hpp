// Data-set files: the samples of one run in HDF5, readable by numpy/h5py without our code.
//
//   import h5py, json
//   f = h5py.File("train.h5")
//   f["p"]           # (N, nTaps) float32, kinematic pressure at the taps
//   f["time"]        # (N,) float64; also agent_y, obstacle_y, agent_cd, agent_cl,
//                    #   obstacle_cd, obstacle_cl (N,) float64
//   json.loads(f.attrs["manifest"])   # config, seed, versions, git revision, ...
//   f.attrs["format"]                 # "perceptfoam dataset v1"
//
// Files are written to `<path>.tmp` and renamed into place, so a file at `path` is always whole
// (a killed or disk-full write leaves no half file behind under the real name). Checksums cover
// the file's metadata (the HDF5 1.8 format) and every dataset chunk (Fletcher32), so a damaged
// file fails to read with an error naming it instead of giving other numbers (files written
// before this have no checksums). The functions serialise their use of libhdf5 (Debian's build
// is not thread-safe), so they may be called from several threads.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "driver/core/sample_file.hpp"

namespace perceptfoam {

class DataSetError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DataSet {
  std::vector<double> time;
  std::vector<double> agentY;
  std::vector<double> obstacleY;
  std::vector<double> agentCd;
  std::vector<double> agentCl;
  std::vector<double> obstacleCd;
  std::vector<double> obstacleCl;
  std::size_t nTaps = 0;
  std::vector<float> p;  // row-major: p[i * nTaps + tap]
  nlohmann::json manifest = nlohmann::json::object();

  std::size_t size() const { return time.size(); }
  float pressure(std::size_t sample, std::size_t tap) const { return p[sample * nTaps + tap]; }
};

// Columns of `samples` (each with nTaps pressures; the pressures are stored as float32).
// Throws DataSetError if a sample has another number of taps.
DataSet dataSetFromSamples(const std::vector<Sample>& samples, std::size_t nTaps,
                           nlohmann::json manifest);

// Writes `data` atomically (`path.tmp`, then rename). Throws DataSetError naming the file when
// the columns have inconsistent lengths or anything fails (e.g. no space left on the device).
void writeDataSet(const std::string& path, const DataSet& data);

// Convenience: dataSetFromSamples (nTaps from the first sample, 0 when there are none), then
// writeDataSet.
void writeDataSet(const std::string& path, const std::vector<Sample>& samples,
                  const nlohmann::json& manifest);

// Reads a file written by writeDataSet (or by anyone following the layout above). Throws
// DataSetError naming the file and the missing or mis-shaped dataset, e.g.
//   "train.h5: missing dataset 'agent_cd'"
//   "train.h5: dataset 'p' has shape (100, 199, 2), expected (100, nTaps)"
DataSet readDataSet(const std::string& path);

}  // namespace perceptfoam
