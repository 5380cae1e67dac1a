#include "learning/state_dict.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace learning {

namespace {

// The input standardisation as two tensors of the state_dict: what the PyTorch twin holds as
// persistent buffers, so a state_dict saved alone keeps it. meta.standardisation keeps a copy for
// readers of before (it is what they load).
const char* const kInputMean = "input_mean";
const char* const kInputStd = "input_std";
// The labels' standardisation of the net's one head (PerceptionNet::label_standardisation), shape
// [outputs]: present only in the files of nets that learned standardised labels.
const char* const kLabelMean = "label_mean";
const char* const kLabelStd = "label_std";

std::string shape_string(const std::vector<int>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

bool in_scope(const std::string& name, const std::vector<std::string>& only) {
  if (only.empty()) return true;
  for (const auto& prefix : only)
    if (name.size() > prefix.size() && name.compare(0, prefix.size(), prefix) == 0 &&
        name[prefix.size()] == '.')
      return true;
  return false;
}

}  // namespace

template <typename T>
nlohmann::json tensor_to_json(const RowMat<T>& value, const std::vector<int>& shape) {
  std::vector<T> data(value.data(), value.data() + value.size());
  for (size_t i = 0; i < data.size(); ++i)
    if (!std::isfinite(data[i]))
      throw std::runtime_error("tensor_to_json: value " + std::to_string(i) + " is not finite");
  return {{"shape", shape}, {"data", data}};
}

template <typename T>
void tensor_from_json(const nlohmann::json& j, const std::vector<int>& expected_shape,
                      RowMat<T>& value, const std::string& what) {
  if (!j.is_object() || !j.contains("shape") || !j.contains("data"))
    throw std::runtime_error(what + ": not a {\"shape\", \"data\"} tensor entry");
  std::vector<int> shape;
  try {
    shape = j.at("shape").get<std::vector<int>>();
  } catch (const nlohmann::json::exception&) {
    throw std::runtime_error(what + ": \"shape\" is not a list of integers");
  }
  if (shape != expected_shape)
    throw std::runtime_error(what + " has shape " + shape_string(shape) + ", expected " +
                             shape_string(expected_shape));
  const auto& data = j.at("data");
  int rows = expected_shape.empty() ? 1 : expected_shape[0], cols = 1;
  for (size_t i = 1; i < expected_shape.size(); ++i) cols *= expected_shape[i];
  if (!data.is_array() || data.size() != static_cast<size_t>(rows) * cols)
    throw std::runtime_error(what + ": \"data\" has " +
                             std::to_string(data.is_array() ? data.size() : 0) + " values, shape " +
                             shape_string(shape) + " needs " +
                             std::to_string(static_cast<size_t>(rows) * cols));
  value.resize(rows, cols);
  T* out = value.data();
  for (size_t i = 0; i < data.size(); ++i) {
    if (!data[i].is_number())
      throw std::runtime_error(what + ": value " + std::to_string(i) + " is not a number");
    // Through double: the file's decimal text is the shortest round-trip form of the value.
    out[i] = static_cast<T>(data[i].get<double>());
  }
}

template <typename T>
nlohmann::json state_dict_to_json(const NamedParameters<T>& params, const nlohmann::json& meta) {
  nlohmann::json j = nlohmann::json::object();
  j["meta"] = meta;
  for (const auto& p : params) {
    try {
      j[p.name] = tensor_to_json(p.param->value, p.param->shape);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error("tensor '" + p.name + "': " + e.what());
    }
  }
  return j;
}

template <typename T>
void load_state_dict(const nlohmann::json& j, const NamedParameters<T>& params,
                     const std::string& source, const std::vector<std::string>& only) {
  if (!j.is_object()) throw std::runtime_error(source + ": not a JSON object of tensors");
  std::vector<std::string> problems;
  std::set<std::string> expected;
  // Parse into temporaries first: a failed load leaves the net untouched.
  std::vector<RowMat<T>> loaded;
  for (const auto& p : params) {
    if (!in_scope(p.name, only)) continue;
    expected.insert(p.name);
    if (!j.contains(p.name)) {
      problems.push_back("missing tensor '" + p.name + "' (shape " + shape_string(p.param->shape) +
                         ")");
      continue;
    }
    try {
      RowMat<T> v;
      tensor_from_json(j.at(p.name), p.param->shape, v, "tensor '" + p.name + "'");
      loaded.push_back(std::move(v));
    } catch (const std::runtime_error& e) {
      problems.push_back(e.what());
    }
  }
  for (const auto& [name, value] : j.items()) {
    if (name == "meta" || name == kInputMean || name == kInputStd || name == kLabelMean ||
        name == kLabelStd || expected.count(name))
      continue;
    if (only.empty()) problems.push_back("unexpected tensor '" + name + "'");
  }
  if (!problems.empty()) {
    std::string message = source + ": cannot load weights:";
    for (const auto& p : problems) message += "\n  " + p;
    throw std::runtime_error(message);
  }
  size_t k = 0;
  for (const auto& p : params)
    if (in_scope(p.name, only)) p.param->value = std::move(loaded[k++]);
}

nlohmann::json rng_to_json(const Rng& rng) {
  const Rng::State s = rng.state();
  return {{"xoshiro256", s.words},
          {"has_spare_normal", s.has_spare_normal},
          {"spare_normal", s.spare_normal}};
}

void rng_from_json(const nlohmann::json& j, Rng& rng) {
  Rng::State s;
  s.words = j.at("xoshiro256").get<std::array<uint64_t, 4>>();
  s.has_spare_normal = j.at("has_spare_normal").get<bool>();
  s.spare_normal = j.at("spare_normal").get<double>();
  rng.set_state(s);
}

void write_json_file(const std::string& path, const nlohmann::json& j) {
  // path.tmp, fsync, rename: a failed write (disk full) leaves the old file and no temporary.
  const std::string tmp = path + ".tmp";
  const std::string text = j.dump();
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0)
    throw std::runtime_error(path + ": cannot open " + tmp + " for writing (" +
                             std::strerror(errno) + ")");
  size_t written = 0;
  int failure = 0;
  while (written < text.size() && failure == 0) {
    const ssize_t n = ::write(fd, text.data() + written, text.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0)
      failure = errno;
    else
      written += static_cast<size_t>(n);
  }
  if (failure == 0 && ::fsync(fd) != 0 && errno != EINVAL) failure = errno;
  if (::close(fd) != 0 && failure == 0) failure = errno;
  if (failure == 0 && std::rename(tmp.c_str(), path.c_str()) != 0) {
    failure = errno;
    ::unlink(tmp.c_str());
    throw std::runtime_error(path + ": cannot rename " + tmp + " into place (" +
                             std::strerror(failure) + ")");
  }
  if (failure != 0) {
    ::unlink(tmp.c_str());
    throw std::runtime_error(path + ": write failed (" + std::strerror(failure) + ")");
  }
}

nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open (missing file?)");
  std::stringstream buffer;
  buffer << in.rdbuf();
  try {
    return nlohmann::json::parse(buffer.str());
  } catch (const nlohmann::json::parse_error& e) {
    throw std::runtime_error(path + ": not valid JSON (" + e.what() + ")");
  }
}

std::string weights_checksum(const nlohmann::json& j) {
  nlohmann::json body = j;
  if (body.is_object() && body.contains("meta") && body["meta"].is_object())
    body["meta"].erase("checksum");
  const std::string text = body.dump();
  uint64_t h = 1469598103934665603ULL;  // FNV-1a 64
  for (unsigned char c : text) h = (h ^ c) * 1099511628211ULL;
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

template <typename T>
void save_weights(const std::string& path, PerceptionNet<T>& net) {
  nlohmann::json j = net_to_json(net);
  j["meta"]["checksum"] = weights_checksum(j);
  write_json_file(path, j);
}

namespace {
void check_meta(const nlohmann::json& j, const std::string& path) {
  if (!j.is_object() || !j.contains("meta"))
    throw std::runtime_error(path + ": no \"meta\" entry (not a PerceptFoam weights file?)");
  const auto& meta = j.at("meta");
  if (meta.value("format", "") != "perceptfoam-state-dict")
    throw std::runtime_error(path + ": meta.format is not \"perceptfoam-state-dict\"");
  if (meta.value("version", 0) != 1)
    throw std::runtime_error(path + ": unsupported format version " +
                             meta.value("version", nlohmann::json()).dump());
  if (meta.contains("checksum") &&
      (!meta.at("checksum").is_string() || meta.at("checksum") != weights_checksum(j)))
    throw std::runtime_error(
        path +
        ": checksum mismatch: its tensors are not the ones its meta.checksum was written with "
        "(the file was changed after it was written: damaged, or edited; an edited file loads "
        "once re-stamped with `driver restamp-weights " +
        path + "`, or without meta.checksum)");
}
}  // namespace

template <typename T>
nlohmann::json net_to_json(PerceptionNet<T>& net) {
  nlohmann::json j = state_dict_to_json(net.parameters(), net.meta());
  const int taps = net.encoder.taps();
  const Standardisation<T>& s = net.encoder.standardisation;
  j[kInputMean] = tensor_to_json(RowMat<T>(s.mean), {taps});
  j[kInputStd] = tensor_to_json(RowMat<T>(s.std), {taps});
  const Standardisation<T>& labels = net.label_standardisation;
  if (labels.mean.size() > 0) {
    const int outputs = static_cast<int>(labels.mean.size());
    j[kLabelMean] = tensor_to_json(RowMat<T>(labels.mean), {outputs});
    j[kLabelStd] = tensor_to_json(RowMat<T>(labels.std), {outputs});
  }
  return j;
}

namespace {

// The file's label_mean / label_std when it has them and the load takes its one head; `kept`
// (the net's own) otherwise. Errors name the file and the tensor.
template <typename T>
Standardisation<T> label_standardisation_of(const nlohmann::json& j, const PerceptionNet<T>& net,
                                            const std::string& source,
                                            const std::vector<std::string>& only,
                                            const Standardisation<T>& kept) {
  const bool has_mean = j.contains(kLabelMean), has_std = j.contains(kLabelStd);
  if (!has_mean && !has_std) return kept;
  if (has_mean != has_std)
    throw std::runtime_error(source + ": tensor '" + (has_mean ? kLabelMean : kLabelStd) +
                             "' without '" + (has_mean ? kLabelStd : kLabelMean) + "'");
  const auto& heads = net.config().heads;
  if (!only.empty() && std::none_of(heads.begin(), heads.end(), [&](const HeadSpec& head) {
        return in_scope(head.name + ".x", only);
      }))
    return kept;  // the head is not loaded: nor are its labels' numbers
  if (heads.size() != 1)
    throw std::runtime_error(source + ": tensors 'label_mean' / 'label_std' belong to a net of " +
                             "one head; this one has " + std::to_string(heads.size()));
  const int outputs = heads.front().sizes.back();
  RowMat<T> mean, std;
  tensor_from_json(j.at(kLabelMean), {outputs}, mean, source + ": tensor '" + kLabelMean + "'");
  tensor_from_json(j.at(kLabelStd), {outputs}, std, source + ": tensor '" + kLabelStd + "'");
  for (Eigen::Index i = 0; i < std.size(); ++i)
    if (!(std(i) > 0))
      throw std::runtime_error(source + ": tensor 'label_std' value " + std::to_string(i) +
                               " is not positive");
  Standardisation<T> labels;
  labels.mean = mean.col(0);
  labels.std = std.col(0);
  return labels;
}

}  // namespace

template <typename T>
void load_net_json(const nlohmann::json& j, PerceptionNet<T>& net, const std::string& source,
                   const LoadOptions& options) {
  check_meta(j, source);
  const bool encoder_loaded = options.only.empty() || in_scope("encoder.x", options.only);
  Standardisation<T> standardisation = net.encoder.standardisation;
  if (options.standardisation && encoder_loaded && j.contains(kInputMean) &&
      j.contains(kInputStd)) {
    // The tensors win over meta: they are what PyTorch shows and edits.
    const int taps = net.encoder.taps();
    RowMat<T> mean, std;
    tensor_from_json(j.at(kInputMean), {taps}, mean, source + ": tensor '" + kInputMean + "'");
    tensor_from_json(j.at(kInputStd), {taps}, std, source + ": tensor '" + kInputStd + "'");
    for (Eigen::Index i = 0; i < std.size(); ++i)
      if (!(std(i) > 0))
        throw std::runtime_error(source + ": tensor 'input_std' value " + std::to_string(i) +
                                 " is not positive");
    standardisation.mean = mean.col(0);  // shape [taps]: a (taps, 1) matrix
    standardisation.std = std.col(0);
  } else if (options.standardisation && encoder_loaded) {  // files of before 2026-12-19
    try {
      const auto& s = j.at("meta").at("standardisation");
      const auto mean = s.at("mean").get<std::vector<double>>();
      const auto std = s.at("std").get<std::vector<double>>();
      if (static_cast<int>(mean.size()) != net.encoder.taps() || mean.size() != std.size())
        throw std::runtime_error(source + ": meta.standardisation has " +
                                 std::to_string(mean.size()) + " taps, the net has " +
                                 std::to_string(net.encoder.taps()));
      standardisation.mean =
          Eigen::Map<const Eigen::VectorXd>(mean.data(), static_cast<Eigen::Index>(mean.size()))
              .cast<T>();
      standardisation.std =
          Eigen::Map<const Eigen::VectorXd>(std.data(), static_cast<Eigen::Index>(std.size()))
              .cast<T>();
    } catch (const nlohmann::json::exception& e) {
      throw std::runtime_error(source + ": meta.standardisation is incomplete (" + e.what() + ")");
    }
  }
  const Standardisation<T> labels =
      label_standardisation_of(j, net, source, options.only, net.label_standardisation);
  load_state_dict(j, net.parameters(), source, options.only);  // throws before changing anything
  net.encoder.standardisation = standardisation;
  net.label_standardisation = labels;
}

template <typename T>
void load_weights(const std::string& path, PerceptionNet<T>& net, const LoadOptions& options) {
  load_net_json(read_json_file(path), net, path, options);
}

PerceptionConfig architecture_of(const nlohmann::json& j, const std::string& source) {
  check_meta(j, source);
  try {
    return PerceptionConfig::from_json(j.at("meta").at("architecture"));
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(source + ": meta.architecture is incomplete (" + e.what() + ")");
  }
}

template <typename T>
PerceptionNet<T> load_perception_net(const std::string& path) {
  const nlohmann::json j = read_json_file(path);
  PerceptionNet<T> net(architecture_of(j, path), 0);
  load_net_json(j, net, path);
  return net;
}

std::string restamp_weights(const std::string& path) {
  nlohmann::json j = read_json_file(path);
  if (j.is_object() && j.contains("meta") && j["meta"].is_object()) j["meta"].erase("checksum");
  PerceptionNet<double> net(architecture_of(j, path), 0);
  load_net_json(j, net, path);  // every tensor present and of its shape
  const std::string checksum = weights_checksum(j);
  j["meta"]["checksum"] = checksum;
  write_json_file(path, j);
  return checksum;
}

#define PERCEPTFOAM_INSTANTIATE(T)                                                              \
  template nlohmann::json tensor_to_json(const RowMat<T>&, const std::vector<int>&);            \
  template void tensor_from_json(const nlohmann::json&, const std::vector<int>&, RowMat<T>&,    \
                                 const std::string&);                                           \
  template nlohmann::json state_dict_to_json(const NamedParameters<T>&, const nlohmann::json&); \
  template void load_state_dict(const nlohmann::json&, const NamedParameters<T>&,               \
                                const std::string&, const std::vector<std::string>&);           \
  template void save_weights(const std::string&, PerceptionNet<T>&);                            \
  template nlohmann::json net_to_json(PerceptionNet<T>&);                                       \
  template void load_net_json(const nlohmann::json&, PerceptionNet<T>&, const std::string&,     \
                              const LoadOptions&);                                              \
  template void load_weights(const std::string&, PerceptionNet<T>&, const LoadOptions&);        \
  template PerceptionNet<T> load_perception_net(const std::string&);
PERCEPTFOAM_INSTANTIATE(float)
PERCEPTFOAM_INSTANTIATE(double)
#undef PERCEPTFOAM_INSTANTIATE

}  // namespace learning
