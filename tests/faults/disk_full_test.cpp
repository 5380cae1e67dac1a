// A full disk (a small tmpfs, filled up): every writer fails with an error naming the file and
// "No space left on device", leaves no half-written file under the final name and the previous
// good file intact; a run that hit the full disk resumes, once there is space again, to the result
// of an undisturbed run. Skipped (and recorded as skipped) where a tmpfs cannot be mounted.
#include <gtest/gtest.h>

#include <sstream>

#include "driver/core/dataset.hpp"
#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/run_lock.hpp"
#include "driver/stages/pretrain.hpp"
#include "driver/stages/rl.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/perception_net.h"
#include "learning/state_dict.h"
#include "tests/faults/fault_util.hpp"
#include "tests/faults/stages.hpp"

namespace perceptfoam {
namespace {

using namespace faults;

#define REQUIRE_DISK(disk, fault)              \
  if (!(disk).mounted()) {                     \
    recordFaultSkipped(fault, (disk).error()); \
    GTEST_SKIP() << (disk).error();            \
  }

const char* const kNoSpace = "No space left on device";

// The files of a folder that a reader could mistake for results: temporaries.
bool noTemporaries(const std::string& folder) {
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(folder))
    if (e.path().extension() == ".tmp") return false;
  return true;
}

TEST(DiskFull, SmallWritersFailCleanlyAndKeepThePreviousFile) {
  SmallDisk disk(4 * 1024 * 1024);
  REQUIRE_DISK(disk, "disk full: json, rotation, weights, log, lock writers");
  const std::string big(5 * 1024 * 1024, 'x');
  int runs = 0, survived = 0, lost = 0;
  const auto check = [&](const std::string& what, bool clean, bool intact) {
    SCOPED_TRACE(what);
    EXPECT_TRUE(clean);
    EXPECT_TRUE(intact);
    ++runs;
    survived += clean && intact;
    lost += !intact;
  };

  // writeJsonAtomically (manifests, summaries, developed.json, ...)
  const std::string json = disk.file("summary.json");
  writeJsonAtomically(json, {{"good", true}});
  const std::string goodJson = readText(json);
  std::string error = errorOf([&] { writeJsonAtomically(json, {{"big", big}}); });
  check(
      "writeJsonAtomically",
      contains(error, json + ".tmp: write failed (" + kNoSpace + ")") && noTemporaries(disk.path()),
      readText(json) == goodJson);

  // writeFileRotating (checkpoints): neither the newest nor the previous file changes.
  const std::string current = disk.file("checkpoint.json"), previous = disk.file("prev.json");
  writeFileRotating(current, previous, "one");
  writeFileRotating(current, previous, "two");
  error = errorOf([&] { writeFileRotating(current, previous, big); });
  check("writeFileRotating",
        contains(error, current + ".tmp: write failed (" + kNoSpace + ")") &&
            noTemporaries(disk.path()),
        readText(current) == "two" && readText(previous) == "one");

  // learning::save_weights (encoder.json, policy.json, value.json)
  const std::string weights = disk.file("encoder.json");
  learning::PerceptionNet<float> small(learning::PerceptionConfig{}, 1);
  learning::save_weights(weights, small);
  const std::string goodWeights = readText(weights);
  disk.fill();
  error = errorOf([&] { learning::save_weights(weights, small); });
  check("save_weights",
        contains(error, weights + ": ") && contains(error, kNoSpace) && noTemporaries(disk.path()),
        readText(weights) == goodWeights);

  // appendJsonLine (loss.jsonl, log.jsonl): all of the line or none of it.
  const std::string log = disk.file("log.jsonl");
  disk.unfill();
  appendJsonLine(log, {{"step", 1}});
  const std::string goodLog = readText(log);
  disk.fill();
  error = errorOf([&] { appendJsonLine(log, {{"big", big}}); });
  check("appendJsonLine", contains(error, log + ": cannot append a log line (" + kNoSpace + ")"),
        readText(log) == goodLog);

  // The run lock: refused, no lock file (nor the taker's record of it) left behind.
  error = errorOf([&] { RunLock(disk.file("run"), {"driver"}); });
  bool noLockFiles = true;
  if (fs::is_directory(disk.file("run")))
    for (const fs::directory_entry& entry : fs::directory_iterator(disk.file("run")))
      noLockFiles = noLockFiles && !RunLock::isLockFile(entry.path().filename().string());
  check("RunLock",
        contains(error, "cannot write the lock (" + std::string(kNoSpace) + ")") ||
            contains(error, "cannot create"),
        noLockFiles);
  recordFault("disk full: json, rotation, weights, log, lock writers", runs, survived, lost);
}

TEST(DiskFull, DataSetWriterFailsCleanlyAndKeepsThePreviousFile) {
  SmallDisk disk(512 * 1024);
  REQUIRE_DISK(disk, "disk full: data set writer");
  const std::string path = disk.file("train.h5");
  writeDataSet(path, waveDataSet(20));
  const DataSet before = readDataSet(path);
  const std::string error = errorOf([&] { writeDataSet(path, waveDataSet(3000)); });
  const bool clean = contains(error, path + ".tmp: ") && noTemporaries(disk.path());
  const DataSet after = readDataSet(path);
  const bool intact = after.p == before.p && after.time == before.time;
  EXPECT_TRUE(clean) << error;
  EXPECT_TRUE(intact);
  recordFault("disk full: data set writer", 1, clean && intact ? 1 : 0, intact ? 0 : 1);
}

// pretrain: stopped after step 15 (checkpoint at 10), resumed on a disk with 64 KB left: fails at
// the next checkpoint, naming it; resumed again with space: the undisturbed run's files exactly.
TEST(DiskFull, PretrainThatHitsAFullDiskResumesToTheUndisturbedResult) {
  SmallDisk disk(24 * 1024 * 1024);
  REQUIRE_DISK(disk, "disk full: pretrain checkpoint");
  TempFolder dir;
  writeDataSet(dir.file("train.h5"), waveDataSet(300));
  const std::string config = writeJson(dir.file("pretrain.json"), faultPretrainConfig());
  std::ostringstream log;
  runPretrain(pretrainOptions(dir.file("train.h5"), dir.file("straight"), config, log));

  const std::string out = disk.file("run");
  PretrainOptions first = pretrainOptions(dir.file("train.h5"), out, config, log);
  first.stopAfterStep = 15;
  runPretrain(first);
  disk.fill(64 * 1024);
  PretrainOptions resume = pretrainOptions(dir.file("train.h5"), out, "", log);
  resume.resume = true;
  const std::string error = errorOf([&] { runPretrain(resume); });
  const bool clear = contains(error, out + "/") && contains(error, kNoSpace);
  const bool kept =
      noTemporaries(out) &&
      !readCheckpointFile(out + "/checkpoint.json", "perceptfoam pretrain checkpoint v1").empty();
  EXPECT_TRUE(clear) << error;
  EXPECT_TRUE(kept);
  disk.unfill();
  const std::string again = errorOf([&] { runPretrain(resume); });
  const bool same = again == "(no error)" &&
                    readText(out + "/loss.jsonl") == readText(dir.file("straight/loss.jsonl")) &&
                    readText(out + "/encoder.json") == readText(dir.file("straight/encoder.json"));
  EXPECT_TRUE(same) << again;
  recordFault("disk full: pretrain checkpoint, then resumed", 1, clear && kept && same ? 1 : 0,
              same ? 0 : 1);
}

// rl (synthetic environment): stopped after episode 2, resumed on a disk with 64 KB left: fails at
// the next checkpoint; resumed with space: the undisturbed learning curve. Once with the newest
// checkpoint also damaged before the resume: the previous one must survive the failed rotation.
TEST(DiskFull, RlRunThatHitsAFullDiskResumesToTheUndisturbedCurve) {
  SmallDisk disk(48 * 1024 * 1024);
  REQUIRE_DISK(disk, "disk full: rl checkpoint");
  TempFolder dir;
  const std::string config = writeJson(dir.file("rl.json"), tinyRlConfig());
  std::ostringstream log;
  runRl(syntheticRl(dir.file("whole"), config, log));
  const std::vector<json> reference = curveOf(dir.file("whole/baseline-seed0"));
  ASSERT_EQ(reference.size(), 4u);

  RlOptions first = syntheticRl(dir.file("part"), config, log);
  first.stopAfterEpisode = 2;
  runRl(first);

  int runs = 0, survived = 0, lost = 0;
  for (const bool damagedFirst : {false, true}) {
    SCOPED_TRACE(damagedFirst ? "newest checkpoint damaged first" : "checkpoints intact");
    const std::string out = disk.file(damagedFirst ? "damaged" : "intact");
    copyTree(dir.file("part"), out);
    if (damagedFirst) damageFile(out + "/baseline-seed0/checkpoint.json", textDamages()[0]);
    disk.fill(64 * 1024);
    RlOptions resume = syntheticRl(out, config, log);
    resume.resume = true;
    const std::string error = errorOf([&] { runRl(resume); });
    const bool clear = contains(error, out + "/baseline-seed0/") && contains(error, kNoSpace);
    EXPECT_TRUE(clear) << error;
    disk.unfill();
    std::ostringstream again;
    resume.progress = &again;
    const std::string second = errorOf([&] { runRl(resume); });
    const bool same = second == "(no error)" && curveOf(out + "/baseline-seed0") == reference;
    EXPECT_TRUE(same) << second << "\n" << again.str();
    ++runs;
    survived += clear && same;
    lost += !same;
    fs::remove_all(out);
  }
  recordFault("disk full: rl checkpoint, then resumed (also after a damaged checkpoint)", runs,
              survived, lost);
}

}  // namespace
}  // namespace perceptfoam
