// HDF5 files of named arrays: what `driver infer` writes (docs/formats.md). Each array is 1-D or
// 2-D (row-major, rows = windows or frames), float32 or float64, Fletcher32-checksummed; the file
// carries a `format` string attribute and a JSON `manifest` attribute. h5py reads them as numpy
// arrays (f["h"][:]).
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace perceptfoam {

struct NamedArray {
  std::string name;                // may hold '/' (a group path, e.g. "heads/perception")
  std::size_t rows = 0, cols = 0;  // cols 0: a 1-D array of `rows` values
  std::vector<double> values;      // row-major, rows * max(cols, 1) values
  bool float32 = true;             // stored as float32 (else float64)
  // String attributes of the dataset (name, value), e.g. {"units", "label"}.
  std::vector<std::pair<std::string, std::string>> attributes = {};
};

// Writes `path` atomically (path.tmp, then rename). Throws DataSetError naming the file.
void writeArrayFile(const std::string& path, const std::string& format,
                    const nlohmann::json& manifest, const std::vector<NamedArray>& arrays);

// Reads the arrays `names` back (as float64) with the file's format and manifest.
struct ArrayFile {
  std::string format;
  nlohmann::json manifest;
  std::vector<NamedArray> arrays;
  const NamedArray& at(const std::string& name) const;
};
ArrayFile readArrayFile(const std::string& path, const std::vector<std::string>& names);

}  // namespace perceptfoam
