#include "driver/core/manifest.hpp"

#include <hdf5.h>
#include <unistd.h>

#include <ctime>
#include <map>
#include <mutex>

#include "driver/core/file_util.hpp"
#include "driver/core/process.hpp"

#ifndef PERCEPTFOAM_SOURCE_DIR
#define PERCEPTFOAM_SOURCE_DIR ""
#endif
#ifndef PERCEPTFOAM_VERSION
#define PERCEPTFOAM_VERSION "unknown"
#endif

namespace perceptfoam {
namespace {

std::string trim(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ' || text.back() == '\r')) {
    text.pop_back();
  }
  return text;
}

std::string compilerVersion() {
#if defined(__clang__)
  return std::string("Clang ") + __clang_version__;
#elif defined(__GNUC__)
  return std::string("GCC ") + __VERSION__;
#else
  return "unknown";
#endif
}

std::string utcNow() {
  std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

std::string hostName() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0) return "unknown";
  return name;
}

nlohmann::json orNull(const std::optional<std::string>& value) {
  return value ? nlohmann::json(*value) : nlohmann::json(nullptr);
}

}  // namespace

GitRevision gitRevision(const std::string& sourceDir) {
  GitRevision result;
  if (sourceDir.empty()) return result;
  std::optional<std::string> head = captureOutput({"git", "-C", sourceDir, "rev-parse", "HEAD"});
  if (!head) return result;
  result.revision = trim(*head);
  std::optional<std::string> status =
      captureOutput({"git", "-C", sourceDir, "status", "--porcelain", "--untracked-files=no"}, 30);
  if (status) result.dirty = !trim(*status).empty();
  return result;
}

std::optional<std::string> debianPackageVersion(const std::string& package) {
  static std::mutex mutex;
  static std::map<std::string, std::optional<std::string>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto found = cache.find(package);
  if (found != cache.end()) return found->second;
  std::optional<std::string> version =
      captureOutput({"dpkg-query", "-W", "-f=${Version}", package});
  if (version) {
    *version = trim(*version);
    if (version->empty()) version.reset();
  }
  cache[package] = version;
  return version;
}

nlohmann::json makeManifest(const nlohmann::json& config, std::optional<std::uint64_t> seed,
                            const std::vector<std::string>& commandLine) {
  GitRevision git = gitRevision(PERCEPTFOAM_SOURCE_DIR);
  unsigned major = 0, minor = 0, release = 0;
  H5get_libversion(&major, &minor, &release);
  return {
      {"format", "perceptfoam manifest v1"},
      {"config", config},
      {"seed", seed ? nlohmann::json(*seed) : nlohmann::json(nullptr)},
      {"perceptfoamVersion", PERCEPTFOAM_VERSION},
      {"git",
       {{"revision", git.revision},
        {"dirty", git.dirty ? nlohmann::json(*git.dirty) : nlohmann::json(nullptr)}}},
      {"openfoamVersion", orNull(debianPackageVersion("openfoam"))},
      {"eigenVersion", orNull(debianPackageVersion("libeigen3-dev"))},
      {"hdf5Version",
       std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(release)},
      {"compiler", compilerVersion()},
      {"hostname", hostName()},
      {"createdUtc", utcNow()},
      {"commandLine", commandLine},
  };
}

void writeJsonAtomically(const std::string& path, const nlohmann::json& json) {
  writeFileAtomically(path, json.dump(2) + "\n");
}

nlohmann::json readJsonFile(const std::string& path) {
  std::string text = readWholeFile(path, "JSON file");
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& error) {
    throw std::runtime_error(path + ": not valid JSON: " + error.what());
  }
}

}  // namespace perceptfoam
