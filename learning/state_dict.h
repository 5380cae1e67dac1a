// Weights files in PyTorch's state_dict layout, as JSON:
//   { "meta": {"format": "perceptfoam-state-dict", "version": 1, "architecture": {...},
//              "standardisation": {"mean": [...], "std": [...]}},
//     "encoder.0.weight": {"shape": [16, 1, 10], "data": [row-major values]}, ... }
// Numbers are written with round-trip precision, so save then load is bit-exact (float and
// double). Loading checks every tensor and fails with one message that names the file and each
// missing, unexpected or mis-shaped tensor.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "learning/perception_net.h"
#include "learning/rng.h"
#include "learning/tensor.h"

namespace learning {

// {"shape": [...], "data": [...]} of a row-major matrix. Throws on NaN/Inf (not JSON).
template <typename T>
nlohmann::json tensor_to_json(const RowMat<T>& value, const std::vector<int>& shape);
// Reads {"shape", "data"} into `value` (resized to the expected shape); `what` names the tensor
// in error messages.
template <typename T>
void tensor_from_json(const nlohmann::json& j, const std::vector<int>& expected_shape,
                      RowMat<T>& value, const std::string& what);

// A state_dict: one entry per parameter plus "meta".
template <typename T>
nlohmann::json state_dict_to_json(const NamedParameters<T>& params, const nlohmann::json& meta);

struct LoadOptions {
  // Load only tensors whose name starts with one of these prefixes followed by '.' (e.g.
  // {"encoder", "gru"} to take a pretrained encoder into a perception or policy net); tensors of
  // the file outside them are ignored. Empty: all tensors, and the file must have exactly the
  // net's tensors.
  std::vector<std::string> only;
  // Take the input standardisation from the file's meta (when the encoder is loaded).
  bool standardisation = true;
};

// Loads a state_dict JSON into named parameters. `source` (a file name) prefixes error messages.
template <typename T>
void load_state_dict(const nlohmann::json& j, const NamedParameters<T>& params,
                     const std::string& source, const std::vector<std::string>& only = {});

// A PerceptionNet as a state_dict JSON object (tensors + meta), and back: the pieces a
// checkpoint is made of. load_net_json checks the meta and takes the standardisation from it.
template <typename T>
nlohmann::json net_to_json(PerceptionNet<T>& net);
template <typename T>
void load_net_json(const nlohmann::json& j, PerceptionNet<T>& net, const std::string& source,
                   const LoadOptions& options = {});

// The weights file of a PerceptionNet. save_weights adds meta.checksum (weights_checksum), which
// loading checks when present, so a damaged file that still parses (a changed digit) is refused;
// files without one (older, or converted from PyTorch) load as before.
template <typename T>
void save_weights(const std::string& path, PerceptionNet<T>& net);
// FNV-1a 64 (16 hex digits) of the JSON text of `j` without meta.checksum.
std::string weights_checksum(const nlohmann::json& j);
template <typename T>
void load_weights(const std::string& path, PerceptionNet<T>& net, const LoadOptions& options = {});
// The architecture in a weights file's meta (its format, version and checksum checked first);
// errors name `source`.
PerceptionConfig architecture_of(const nlohmann::json& j, const std::string& source);
// Builds the net described by the file's meta.architecture (all its heads) and loads it.
template <typename T>
PerceptionNet<T> load_perception_net(const std::string& path);

// A weights file edited on purpose (its tensors changed after it was written) fails its checksum.
// This checks that it still loads as the network its meta describes, then writes a fresh
// meta.checksum into it (atomically). Returns the new checksum; throws naming the file.
std::string restamp_weights(const std::string& path);

// The generator's full state (for checkpoints that resume bit-identically).
nlohmann::json rng_to_json(const Rng& rng);
void rng_from_json(const nlohmann::json& j, Rng& rng);

// JSON files: written to "<path>.tmp" then renamed (a crash never leaves half a file);
// read with errors that name the file.
void write_json_file(const std::string& path, const nlohmann::json& j);
nlohmann::json read_json_file(const std::string& path);

}  // namespace learning
