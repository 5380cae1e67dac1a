#include "driver/core/dataset.hpp"

#include <hdf5.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <mutex>

#include "driver/core/file_util.hpp"
#include "driver/core/hdf5_util.hpp"

namespace perceptfoam {
namespace {

const char* const kColumnNames[7] = {"time",     "agent_y",     "obstacle_y", "agent_cd",
                                     "agent_cl", "obstacle_cd", "obstacle_cl"};

std::vector<double> DataSet::*const kColumns[7] = {
    &DataSet::time,    &DataSet::agentY,     &DataSet::obstacleY, &DataSet::agentCd,
    &DataSet::agentCl, &DataSet::obstacleCd, &DataSet::obstacleCl};

std::string shapeText(const std::vector<hsize_t>& dims) {
  std::string text = "(";
  for (size_t i = 0; i < dims.size(); ++i) text += (i ? ", " : "") + std::to_string(dims[i]);
  return text + (dims.size() == 1 ? ",)" : ")");
}

void writeFile(const std::string& file, const DataSet& data) {
  auto fail = [&](const std::string& what) {
    throw DataSetError(file + ": cannot write " + what + " (" + hdf5Message() + ")");
  };
  // Everything the file uses is covered by a checksum, so a damaged file is refused instead of read
  // as other numbers: the 1.8 file format checksums the metadata (superblock v2, object headers v2;
  // still readable by any HDF5 >= 1.8, h5py included), and Fletcher32 each chunk of every dataset.
  Handle access(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  H5Pset_libver_bounds(access.get(), H5F_LIBVER_V18, H5F_LIBVER_V18);
  Handle h5(H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, access.get()), H5Fclose);
  if (!h5.valid()) fail("the file");
  const hsize_t n = data.size();

  Handle columnProperties(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (n > 0) {
    const hsize_t chunk = std::min<hsize_t>(n, 65536);
    H5Pset_chunk(columnProperties.get(), 1, &chunk);
    H5Pset_fletcher32(columnProperties.get());
  }
  for (int c = 0; c < 7; ++c) {
    Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose);
    Handle set(H5Dcreate2(h5.get(), kColumnNames[c], H5T_IEEE_F64LE, space.get(), H5P_DEFAULT,
                          columnProperties.get(), H5P_DEFAULT),
               H5Dclose);
    const std::vector<double>& column = data.*kColumns[c];
    if (!set.valid() || (n > 0 && H5Dwrite(set.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL,
                                           H5P_DEFAULT, column.data()) < 0)) {
      fail(std::string("dataset '") + kColumnNames[c] + "'");
    }
  }

  // p is most of the file: chunked and deflated (h5py and numpy read it transparently).
  hsize_t dims[2] = {n, hsize_t(data.nTaps)};
  Handle space(H5Screate_simple(2, dims, nullptr), H5Sclose);
  Handle properties(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (n > 0 && data.nTaps > 0) {
    hsize_t chunk[2] = {std::min<hsize_t>(n, 1024), hsize_t(data.nTaps)};
    H5Pset_chunk(properties.get(), 2, chunk);
    if (H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0) {
      H5Pset_shuffle(properties.get());
      H5Pset_deflate(properties.get(), 4);
    }
    H5Pset_fletcher32(properties.get());
  }
  Handle p(H5Dcreate2(h5.get(), "p", H5T_IEEE_F32LE, space.get(), H5P_DEFAULT, properties.get(),
                      H5P_DEFAULT),
           H5Dclose);
  if (!p.valid() ||
      (n > 0 && data.nTaps > 0 &&
       H5Dwrite(p.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.p.data()) < 0)) {
    fail("dataset 'p'");
  }

  if (!writeStringAttribute(h5.get(), "format", "perceptfoam dataset v1"))
    fail("attribute 'format'");
  if (!writeStringAttribute(h5.get(), "manifest", data.manifest.dump(2)))
    fail("attribute 'manifest'");

  if (H5Fflush(h5.get(), H5F_SCOPE_GLOBAL) < 0 || !h5.close()) fail("the file (flush)");
}

}  // namespace

DataSet dataSetFromSamples(const std::vector<Sample>& samples, std::size_t nTaps,
                           nlohmann::json manifest) {
  DataSet data;
  data.nTaps = nTaps;
  data.manifest = std::move(manifest);
  data.p.reserve(samples.size() * nTaps);
  for (const Sample& s : samples) {
    if (s.p.size() != nTaps) {
      throw DataSetError("sample at t = " + std::to_string(s.time) + " has " +
                         std::to_string(s.p.size()) + " taps, expected " + std::to_string(nTaps));
    }
    data.time.push_back(s.time);
    data.agentY.push_back(s.agentY);
    data.obstacleY.push_back(s.obstacleY);
    data.agentCd.push_back(s.agentCd);
    data.agentCl.push_back(s.agentCl);
    data.obstacleCd.push_back(s.obstacleCd);
    data.obstacleCl.push_back(s.obstacleCl);
    for (double value : s.p) data.p.push_back(float(value));
  }
  return data;
}

void writeDataSet(const std::string& path, const DataSet& data) {
  std::lock_guard<std::mutex> lock(hdf5Mutex());
  silenceHdf5();
  for (int c = 0; c < 7; ++c) {
    if ((data.*kColumns[c]).size() != data.size()) {
      throw DataSetError(path + ": column '" + kColumnNames[c] + "' has " +
                         std::to_string((data.*kColumns[c]).size()) + " values, 'time' has " +
                         std::to_string(data.size()));
    }
  }
  if (data.p.size() != data.size() * data.nTaps) {
    throw DataSetError(path + ": 'p' has " + std::to_string(data.p.size()) + " values, expected " +
                       std::to_string(data.size()) + " x " + std::to_string(data.nTaps));
  }
  const std::string temporary = path + ".tmp";
  try {
    writeFile(temporary, data);
    syncPath(temporary);
  } catch (const std::exception& error) {
    std::remove(temporary.c_str());
    throw DataSetError(error.what());
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    int error = errno;
    std::remove(temporary.c_str());
    throw DataSetError(path + ": cannot rename " + temporary + " into place (" +
                       systemErrorText(error) + ")");
  }
  syncPath(parentFolder(path));
}

void writeDataSet(const std::string& path, const std::vector<Sample>& samples,
                  const nlohmann::json& manifest) {
  std::size_t nTaps = samples.empty() ? 0 : samples.front().p.size();
  writeDataSet(path, dataSetFromSamples(samples, nTaps, manifest));
}

DataSet readDataSet(const std::string& path) {
  std::lock_guard<std::mutex> lock(hdf5Mutex());
  silenceHdf5();
  std::error_code ignored;
  if (!std::filesystem::is_regular_file(path, ignored)) {
    throw DataSetError(path + ": no such data-set file");
  }
  Handle h5(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!h5.valid()) {
    throw DataSetError(path + ": not a readable HDF5 file, truncated or corrupted (" +
                       hdf5Message() + ")");
  }
  auto fail = [&](const std::string& reason) { throw DataSetError(path + ": " + reason); };

  // Opens a dataset and returns its shape, after checking it holds floating-point numbers.
  auto open = [&](const char* name, std::vector<hsize_t>& dims) -> hid_t {
    if (H5Lexists(h5.get(), name, H5P_DEFAULT) <= 0)
      fail(std::string("missing dataset '") + name + "'");
    hid_t set = H5Dopen2(h5.get(), name, H5P_DEFAULT);
    if (set < 0) fail(std::string("cannot open dataset '") + name + "' (" + hdf5Message() + ")");
    Handle type(H5Dget_type(set), H5Tclose);
    Handle space(H5Dget_space(set), H5Sclose);
    int rank = H5Sget_simple_extent_ndims(space.get());
    if (H5Tget_class(type.get()) != H5T_FLOAT || rank < 0) {
      H5Dclose(set);
      fail(std::string("dataset '") + name + "' must hold floating-point numbers");
    }
    dims.assign(size_t(rank), 0);
    H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
    return set;
  };

  DataSet data;
  std::vector<hsize_t> dims;
  {
    Handle time(open("time", dims), H5Dclose);
    if (dims.size() != 1) fail("dataset 'time' has shape " + shapeText(dims) + ", expected (N,)");
  }
  const hsize_t n = dims[0];
  for (int c = 0; c < 7; ++c) {
    Handle set(open(kColumnNames[c], dims), H5Dclose);
    if (dims != std::vector<hsize_t>{n}) {
      fail(std::string("dataset '") + kColumnNames[c] + "' has shape " + shapeText(dims) +
           ", expected (" + std::to_string(n) + ",)");
    }
    std::vector<double>& column = data.*kColumns[c];
    column.resize(n);
    if (n > 0 &&
        H5Dread(set.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, column.data()) < 0) {
      fail(std::string("cannot read dataset '") + kColumnNames[c] + "' (" + hdf5Message() + ")");
    }
  }
  {
    Handle p(open("p", dims), H5Dclose);
    if (dims.size() != 2 || dims[0] != n) {
      fail("dataset 'p' has shape " + shapeText(dims) + ", expected (" + std::to_string(n) +
           ", nTaps)");
    }
    data.nTaps = dims[1];
    data.p.resize(n * dims[1]);
    if (!data.p.empty() &&
        H5Dread(p.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.p.data()) < 0) {
      fail("cannot read dataset 'p' (" + hdf5Message() + ")");
    }
  }

  if (H5Aexists(h5.get(), "manifest") <= 0) fail("missing attribute 'manifest' on the root group");
  Handle attribute(H5Aopen(h5.get(), "manifest", H5P_DEFAULT), H5Aclose);
  Handle type(H5Aget_type(attribute.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_STRING) fail("attribute 'manifest' must be a string");
  std::string text;
  if (H5Tis_variable_str(type.get()) > 0) {
    Handle memory(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(memory.get(), H5T_VARIABLE);
    H5Tset_cset(memory.get(), H5Tget_cset(type.get()));
    char* value = nullptr;
    if (H5Aread(attribute.get(), memory.get(), &value) < 0) {
      fail("cannot read attribute 'manifest' (" + hdf5Message() + ")");
    }
    text = value != nullptr ? value : "";
    H5free_memory(value);
  } else {
    std::vector<char> buffer(H5Tget_size(type.get()) + 1, '\0');
    if (H5Aread(attribute.get(), type.get(), buffer.data()) < 0) {
      fail("cannot read attribute 'manifest' (" + hdf5Message() + ")");
    }
    text = buffer.data();
  }
  try {
    data.manifest = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error&) {
    fail("attribute 'manifest' is not valid JSON");
  }
  return data;
}

}  // namespace perceptfoam
