// The manifest: what produced a case or a data set, so that any result can be traced back and
// rerun. It is written beside every case and data set (and embedded in the HDF5 file).
//
//   {
//     "format": "perceptfoam manifest v1",
//     "config": { ... the fully resolved case configuration ... },
//     "seed": 1,                                  // or null
//     "perceptfoamVersion": "0.1.0",
//     "git": {"revision": "3b1862f...", "dirty": false},   // "unknown"/null outside a checkout
//     "openfoamVersion": "1912.200626-1+b1",      // dpkg version of `openfoam`, or null
//     "eigenVersion": "3.4.0-4",                  // dpkg version of libeigen3-dev, or null
//     "hdf5Version": "1.10.8",
//     "compiler": "GCC 12.2.0",
//     "hostname": "node12",
//     "createdUtc": "2026-12-14T16:22:05Z",
//     "commandLine": ["driver", "dataset", "--config", "train.json"]
//   }
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace perceptfoam {

struct GitRevision {
  std::string revision = "unknown";  // full commit hash
  std::optional<bool> dirty;         // tracked files modified; nullopt when unknown
};

// The revision of the checkout at `sourceDir` (git must be on PATH; failures give "unknown").
GitRevision gitRevision(const std::string& sourceDir);

// The installed version of a Debian package (dpkg-query), or nullopt. Cached per package.
std::optional<std::string> debianPackageVersion(const std::string& package);

// The manifest above for `config`; the git revision is that of PERCEPTFOAM_SOURCE_DIR (the
// source tree this driver was built from).
nlohmann::json makeManifest(const nlohmann::json& config, std::optional<std::uint64_t> seed,
                            const std::vector<std::string>& commandLine);

// Writes `json` (indented, newline-terminated) to `path` atomically: `path.tmp`, fsync, rename.
// Throws std::runtime_error naming the file on failure.
void writeJsonAtomically(const std::string& path, const nlohmann::json& json);

// Reads a JSON file; throws std::runtime_error "<path>: cannot open ..." or
// "<path>: not valid JSON: ...".
nlohmann::json readJsonFile(const std::string& path);

}  // namespace perceptfoam
