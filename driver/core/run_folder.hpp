// A stage's output folder and the part of its lifecycle every resumable stage shares:
//   - the folder's lock (RunLock) is held while the RunFolder lives: one invocation per folder;
//   - a fresh run refuses a folder that already holds a checkpoint (no silent overwrite);
//   - `--resume` reads RUN/checkpoint.json, falling back to checkpoint.prev.json when it is
//     damaged (the damaged file is kept as .damaged), and refuses a folder without either;
//   - checkpoints are checksummed and rotated: the previous one stays until the new one is
//     completely on disk;
//   - JSON-line logs are cut back on resume to what the checkpoint covers (a killed run may have
//     logged past its last checkpoint), so a resumed run writes the same lines as an unbroken one;
//   - the manifest is written by the fresh run and each resume is appended to it.
// The stage keeps what is its own: what a checkpoint holds, what a log line says.
#pragma once

#include <functional>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/core/run_lock.hpp"

namespace perceptfoam {

// A resume's config check: every field of the checkpoint's config `saved` must have the same
// value in `given` (read from `givenSource`), but the `free` ones (that change no result). Throws
// TrainingError "<givenSource>: field 'F' = V differs from the checkpoint's W (<checkpointUsed>)".
void requireCheckpointConfig(nlohmann::json saved, nlohmann::json given,
                             const std::vector<std::string>& free, const std::string& givenSource,
                             const std::string& checkpointUsed);

class RunFolder {
 public:
  // Creates `dir` when missing and takes its lock (RunLockBusy when another live process holds it;
  // `commandLine` is recorded in the lock, stale-lock messages go to `messages`). `stage` names
  // the stage in messages ("pretrain", "rl"); `checkpointFormat` is the "format" every checkpoint
  // of the stage carries (a file of another stage is refused).
  RunFolder(std::string dir, std::string stage, std::string checkpointFormat,
            const std::vector<std::string>& commandLine, std::ostream* messages = nullptr);

  const std::string& dir() const { return dir_; }
  std::string file(const std::string& name) const;  // RUN/name

  bool hasCheckpoint() const;  // checkpoint.json or checkpoint.prev.json exists
  // A fresh run's check, before it changes anything in RUN. Throws TrainingError "<RUN> already
  // holds a checkpoint (<stage>); pass --resume to continue it, or choose another --out" when
  // hasCheckpoint(). A stage whose finished run leaves no checkpoint (perceive) names its final
  // files in `finished` (regular expressions of file names): one of them in RUN throws "<RUN>
  // holds the final files of a <stage> run (<file>) and no checkpoint to resume; choose another
  // --out, or delete <RUN> to run it again".
  void refuseCheckpoint(const std::vector<std::string>& finished = {}) const;
  // The checkpoint to resume from; `used` receives the file read. Throws TrainingError when there
  // is none ("<RUN>: --resume needs a checkpoint.json (or checkpoint.prev.json), there is none")
  // or neither is readable.
  nlohmann::json readCheckpoint(std::ostream& progress, std::string& used) const;
  void writeCheckpoint(nlohmann::json checkpoint) const;
  // Removes checkpoint.json and checkpoint.prev.json: for a stage whose final files leave nothing
  // to resume (perceive; a fresh run then refuses the folder by its final files).
  void discardCheckpoints() const;

  // Rewrites RUN/name keeping the lines for which `keep` is true, then `extra` (a resume: the
  // lines the checkpoint covers). A missing log counts as empty.
  void cutLog(const std::string& name, const std::function<bool(const nlohmann::json&)>& keep,
              const std::vector<nlohmann::json>& extra = {}) const;
  void appendLog(const std::string& name, const nlohmann::json& line) const;

  // RUN/manifest.json of a fresh run.
  void writeManifest(const nlohmann::json& manifest) const;
  // Appends `entry` to the manifest's "resumes" (a manifest missing from an old run is started).
  void recordResume(const nlohmann::json& entry) const;

 private:
  std::string dir_, stage_, format_;
  RunLock lock_;
};

}  // namespace perceptfoam
