#include "driver/core/array_file.hpp"

#include <cstdio>

#include "driver/core/dataset.hpp"
#include "driver/core/file_util.hpp"
#include "driver/core/hdf5_util.hpp"

namespace perceptfoam {
namespace {

std::string readStringAttribute(hid_t file, const char* name) {
  if (H5Aexists(file, name) <= 0) throw DataSetError(std::string("no attribute '") + name + "'");
  Handle attribute(H5Aopen(file, name, H5P_DEFAULT), H5Aclose);
  Handle memory(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(memory.get(), H5T_VARIABLE);
  H5Tset_cset(memory.get(), H5T_CSET_UTF8);
  char* value = nullptr;
  if (H5Aread(attribute.get(), memory.get(), &value) < 0)
    throw DataSetError(std::string("attribute '") + name + "' (" + hdf5Message() + ")");
  std::string text = value ? value : "";
  H5free_memory(value);
  return text;
}

void writeFile(const std::string& file, const std::string& format, const nlohmann::json& manifest,
               const std::vector<NamedArray>& arrays) {
  Handle access(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  H5Pset_libver_bounds(access.get(), H5F_LIBVER_V18, H5F_LIBVER_V18);  // checksummed metadata
  Handle h5(H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, access.get()), H5Fclose);
  if (!h5.valid()) throw DataSetError("the file (" + hdf5Message() + ")");
  Handle links(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(links.get(), 1);
  for (const NamedArray& a : arrays) {
    const int rank = a.cols ? 2 : 1;
    const hsize_t dims[2] = {a.rows, a.cols};
    if (a.values.size() != a.rows * (a.cols ? a.cols : 1))
      throw DataSetError("dataset '" + a.name + "': " + std::to_string(a.values.size()) +
                         " values for its shape");
    Handle space(H5Screate_simple(rank, dims, nullptr), H5Sclose);
    Handle properties(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    if (a.rows > 0) {
      const hsize_t chunk[2] = {std::min<hsize_t>(a.rows, 4096), a.cols};
      H5Pset_chunk(properties.get(), rank, chunk);
      H5Pset_fletcher32(properties.get());
    }
    Handle set(H5Dcreate2(h5.get(), a.name.c_str(), a.float32 ? H5T_IEEE_F32LE : H5T_IEEE_F64LE,
                          space.get(), links.get(), properties.get(), H5P_DEFAULT),
               H5Dclose);
    if (!set.valid() || (a.rows > 0 && H5Dwrite(set.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL,
                                                H5P_DEFAULT, a.values.data()) < 0))
      throw DataSetError("dataset '" + a.name + "' (" + hdf5Message() + ")");
    for (const auto& [name, value] : a.attributes)
      if (!writeStringAttribute(set.get(), name.c_str(), value))
        throw DataSetError("dataset '" + a.name + "': attribute '" + name + "' (" + hdf5Message() +
                           ")");
  }
  for (const auto& [name, value] :
       {std::pair<const char*, std::string>{"format", format}, {"manifest", manifest.dump(2)}})
    if (!writeStringAttribute(h5.get(), name, value))
      throw DataSetError(std::string("attribute '") + name + "' (" + hdf5Message() + ")");
  if (H5Fflush(h5.get(), H5F_SCOPE_GLOBAL) < 0 || !h5.close())
    throw DataSetError("the file (flush: " + hdf5Message() + ")");
}

}  // namespace

void writeArrayFile(const std::string& path, const std::string& format,
                    const nlohmann::json& manifest, const std::vector<NamedArray>& arrays) {
  std::lock_guard<std::mutex> lock(hdf5Mutex());
  silenceHdf5();
  const std::string temporary = path + ".tmp";
  try {
    writeFile(temporary, format, manifest, arrays);
    syncPath(temporary);
  } catch (const std::exception& error) {
    std::remove(temporary.c_str());
    throw DataSetError(path + ": cannot write " + error.what());
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    std::remove(temporary.c_str());
    throw DataSetError(path + ": cannot rename " + temporary + " into place");
  }
  syncPath(parentFolder(path));
}

const NamedArray& ArrayFile::at(const std::string& name) const {
  for (const NamedArray& a : arrays)
    if (a.name == name) return a;
  throw DataSetError("no array '" + name + "'");
}

ArrayFile readArrayFile(const std::string& path, const std::vector<std::string>& names) {
  std::lock_guard<std::mutex> lock(hdf5Mutex());
  silenceHdf5();
  Handle h5(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!h5.valid()) throw DataSetError(path + ": cannot open (" + hdf5Message() + ")");
  ArrayFile out;
  try {
    out.format = readStringAttribute(h5.get(), "format");
    out.manifest = nlohmann::json::parse(readStringAttribute(h5.get(), "manifest"));
    for (const std::string& name : names) {
      Handle set(H5Dopen2(h5.get(), name.c_str(), H5P_DEFAULT), H5Dclose);
      if (!set.valid()) throw DataSetError("no dataset '" + name + "'");
      Handle space(H5Dget_space(set.get()), H5Sclose);
      hsize_t dims[2] = {0, 0};
      const int rank = H5Sget_simple_extent_dims(space.get(), dims, nullptr);
      NamedArray a;
      a.name = name, a.rows = dims[0], a.cols = rank == 2 ? dims[1] : 0;
      a.values.resize(a.rows * (a.cols ? a.cols : 1));
      if (!a.values.empty() &&
          H5Dread(set.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, a.values.data()) < 0)
        throw DataSetError("dataset '" + name + "' (" + hdf5Message() + ")");
      out.arrays.push_back(std::move(a));
    }
  } catch (const std::exception& e) {
    throw DataSetError(path + ": " + e.what());
  }
  return out;
}

}  // namespace perceptfoam
