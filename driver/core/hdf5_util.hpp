// HDF5 plumbing shared by the driver's HDF5 files (data sets, inference outputs): an owning
// handle, the library lock, and HDF5's innermost error message. Internal to driver_core.
#pragma once

#include <hdf5.h>

#include <mutex>
#include <string>

namespace perceptfoam {

// Owns one HDF5 identifier and closes it with the matching H5*close function.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Handle() {
    if (id_ >= 0) closer_(id_);
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Closes now and reports whether the close succeeded (closing a file flushes it).
  bool close() {
    herr_t status = id_ >= 0 ? closer_(id_) : 0;
    id_ = -1;
    return status >= 0;
  }

 private:
  hid_t id_;
  Closer closer_;
};

// Debian's serial libhdf5 is not thread-safe: every use of the library in this file holds this
// lock, so data sets may be written from several runner threads (--jobs) at once.
inline std::mutex& hdf5Mutex() {
  static std::mutex mutex;
  return mutex;
}

// HDF5 prints its error stack to stderr by default; we report errors ourselves, with the text
// of the innermost HDF5 message.
inline void silenceHdf5() {
  static bool done = false;
  if (!done) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    done = true;
  }
}

inline std::string hdf5Message() {
  std::string message;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned, const H5E_error2_t* error, void* data) -> herr_t {
        auto* text = static_cast<std::string*>(data);
        if (text->empty() && error->desc != nullptr) *text = error->desc;
        return 0;
      },
      &message);
  H5Eclear2(H5E_DEFAULT);
  return message.empty() ? "HDF5 error" : message;
}

// A string attribute as variable-length UTF-8 (h5py returns it as str); false on failure.
inline bool writeStringAttribute(hid_t file, const char* name, const std::string& value) {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), H5T_VARIABLE);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  Handle scalar(H5Screate(H5S_SCALAR), H5Sclose);
  Handle attribute(H5Acreate2(file, name, type.get(), scalar.get(), H5P_DEFAULT, H5P_DEFAULT),
                   H5Aclose);
  const char* text = value.c_str();
  return attribute.valid() && H5Awrite(attribute.get(), type.get(), &text) >= 0;
}

}  // namespace perceptfoam
