#include "driver/core/run_folder.hpp"

#include <algorithm>
#include <filesystem>
#include <regex>

#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/run_files.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;
using nlohmann::json;

void requireCheckpointConfig(json saved, json given, const std::vector<std::string>& free,
                             const std::string& givenSource, const std::string& checkpointUsed) {
  for (const std::string& field : free) saved.erase(field), given.erase(field);
  for (auto it = saved.begin(); it != saved.end(); ++it)
    if (given[it.key()] != it.value())
      throw TrainingError(givenSource + ": field '" + it.key() + "' = " + given[it.key()].dump() +
                          " differs from the checkpoint's " + it.value().dump() + " (" +
                          checkpointUsed + ")");
}

RunFolder::RunFolder(std::string dir, std::string stage, std::string checkpointFormat,
                     const std::vector<std::string>& commandLine, std::ostream* messages)
    : dir_(std::move(dir)),
      stage_(std::move(stage)),
      format_(std::move(checkpointFormat)),
      lock_(dir_, commandLine, messages) {}

std::string RunFolder::file(const std::string& name) const {
  return (fs::path(dir_) / name).string();
}

bool RunFolder::hasCheckpoint() const {
  return fs::exists(file("checkpoint.json")) || fs::exists(file("checkpoint.prev.json"));
}

void RunFolder::refuseCheckpoint(const std::vector<std::string>& finished) const {
  if (hasCheckpoint())
    throw TrainingError(dir_ + " already holds a checkpoint (" + stage_ +
                        "); pass --resume to continue it, or choose another --out");
  if (finished.empty() || !fs::is_directory(dir_)) return;
  std::vector<std::regex> patterns;
  for (const std::string& pattern : finished) patterns.emplace_back(pattern);
  std::vector<std::string> names;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir_))
    names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  for (const std::regex& pattern : patterns)  // the first pattern's file is named first
    for (const std::string& name : names)
      if (std::regex_match(name, pattern))
        throw TrainingError(dir_ + " holds the final files of a " + stage_ + " run (" + name +
                            ") and no checkpoint to resume; choose another --out, or delete " +
                            dir_ + " to run it again");
}

json RunFolder::readCheckpoint(std::ostream& progress, std::string& used) const {
  if (!hasCheckpoint())
    throw TrainingError(
        dir_ + ": --resume needs a checkpoint.json (or checkpoint.prev.json), there is none");
  return loadCheckpointWithFallback(file("checkpoint.json"), file("checkpoint.prev.json"), format_,
                                    stage_, progress, used);
}

void RunFolder::writeCheckpoint(json checkpoint) const {
  writeCheckpointFile(file("checkpoint.json"), file("checkpoint.prev.json"), std::move(checkpoint));
}

void RunFolder::discardCheckpoints() const {
  fs::remove(file("checkpoint.json"));
  fs::remove(file("checkpoint.prev.json"));
}

void RunFolder::cutLog(const std::string& name, const std::function<bool(const json&)>& keep,
                       const std::vector<json>& extra) const {
  std::string text;
  for (const json& line : readJsonLines(file(name)))
    if (keep(line)) text += line.dump() + "\n";
  for (const json& line : extra) text += line.dump() + "\n";
  writeFileAtomically(file(name), text);
}

void RunFolder::appendLog(const std::string& name, const json& line) const {
  appendJsonLine(file(name), line);
}

void RunFolder::writeManifest(const json& manifest) const {
  writeJsonAtomically(file("manifest.json"), manifest);
}

void RunFolder::recordResume(const json& entry) const {
  json manifest =
      fs::exists(file("manifest.json")) ? readJsonFile(file("manifest.json")) : json::object();
  manifest["resumes"].push_back(entry);
  writeJsonAtomically(file("manifest.json"), manifest);
}

}  // namespace perceptfoam
