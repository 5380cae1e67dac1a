// Damaged checkpoints: a run stopped as if killed has its newest checkpoint truncated, emptied,
// overwritten in the middle, changed by one digit or deleted; the resume must say which file is
// unreadable, continue from the previous checkpoint and end exactly as an undisturbed run (rl on
// the synthetic environment: the log.jsonl learning curve bit for bit; pretrain: loss.jsonl and
// encoder.json byte for byte; perceive: log.jsonl, predictions.json and the weights byte for
// byte). With both checkpoints damaged the resume must refuse, naming them.
#include <gtest/gtest.h>

#include <sstream>

#include "driver/stages/perceive.hpp"
#include "driver/stages/pretrain.hpp"
#include "driver/stages/rl.hpp"
#include "tests/faults/fault_util.hpp"
#include "tests/faults/stages.hpp"

namespace perceptfoam {
namespace {

using namespace faults;

// Every way a newest checkpoint is damaged here: the text damages, and a deleted file (a kill
// between the two renames of a rotation).
std::vector<Damage> checkpointDamages() {
  std::vector<Damage> d = textDamages();
  d.push_back({"deleted", [](const std::string&) { return std::string("<deleted>"); }});
  return d;
}

void applyDamage(const std::string& path, const Damage& damage) {
  if (damage.name == "deleted")
    fs::remove(path);
  else
    damageFile(path, damage);
}

// A copy of the stopped run `part` as `out` with its newest checkpoint damaged; returns the
// damaged checkpoint's path.
std::string damagedCopy(const std::string& part, const std::string& out, const Damage& damage) {
  copyTree(part, out);
  const std::string checkpoint = out + "/checkpoint.json";
  applyDamage(checkpoint, damage);
  return checkpoint;
}

// Whether a resume's messages name the damaged checkpoint of `out` and the previous one it fell
// back on.
bool toldFallBack(const std::string& messages, const std::string& out) {
  return contains(messages, out + "/checkpoint.json") &&
         contains(messages, "using the previous checkpoint " + out + "/checkpoint.prev.json");
}

// ---- rl ----

class RlCheckpointFaults : public ::testing::Test {
 protected:
  // Built once: an undisturbed 4-episode run and one stopped after episode 2 (checkpoint.json
  // after episode 2, checkpoint.prev.json after episode 1).
  static void SetUpTestSuite() {
    dir_ = new TempFolder;
    config_ = writeJson(dir_->file("rl.json"), tinyRlConfig());
    std::ostringstream log;
    runRl(syntheticRl(dir_->file("whole"), config_, log));
    RlOptions part = syntheticRl(dir_->file("part"), config_, log);
    part.stopAfterEpisode = 2;
    runRl(part);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string run(const std::string& out) { return out + "/baseline-seed0"; }

  static TempFolder* dir_;
  static std::string config_;
};
TempFolder* RlCheckpointFaults::dir_ = nullptr;
std::string RlCheckpointFaults::config_;

TEST_F(RlCheckpointFaults, DamagedNewestCheckpointFallsBackAndEndsAsTheUndisturbedRun) {
  const std::vector<json> reference = curveOf(run(dir_->file("whole")));
  ASSERT_EQ(reference.size(), 4u);
  const std::string referencePolicy = readText(run(dir_->file("whole")) + "/policy.json");
  ASSERT_EQ(curveOf(run(dir_->file("part"))).size(), 2u);
  int runs = 0, survived = 0, lost = 0;
  for (const Damage& damage : checkpointDamages()) {
    SCOPED_TRACE(damage.name);
    const std::string out = dir_->file("damaged-" + std::to_string(runs));
    copyTree(dir_->file("part"), out);
    const std::string checkpoint = run(out) + "/checkpoint.json";
    applyDamage(checkpoint, damage);
    ++runs;
    std::ostringstream log;
    RlOptions resume = syntheticRl(out, config_, log);
    resume.resume = true;
    const std::string error = errorOf([&] { runRl(resume); });
    const bool told =
        contains(log.str(), checkpoint) &&
        contains(log.str(), "using the previous checkpoint " + run(out) + "/checkpoint.prev.json");
    const bool same = error == "(no error)" && curveOf(run(out)) == reference &&
                      readText(run(out) + "/policy.json") == referencePolicy;
    EXPECT_EQ(error, "(no error)");
    EXPECT_TRUE(told) << log.str();
    EXPECT_TRUE(same) << "the resumed learning curve differs from the undisturbed run";
    survived += told && same;
    lost += !same;
  }
  recordFault("damaged rl checkpoint.json (6 kinds)", runs, survived, lost);
}

TEST_F(RlCheckpointFaults, BothCheckpointsDamagedIsRefusedNamingThem) {
  const std::string out = dir_->file("both");
  copyTree(dir_->file("part"), out);
  damageFile(run(out) + "/checkpoint.json", textDamages()[0]);
  damageFile(run(out) + "/checkpoint.prev.json", textDamages()[2]);
  const std::string logBefore = readText(run(out) + "/log.jsonl");
  std::ostringstream log;
  RlOptions resume = syntheticRl(out, config_, log);
  resume.resume = true;
  const std::string error = errorOf([&] { runRl(resume); });
  const std::string everything = error + "\n" + log.str();
  const bool named = contains(error, run(out) + "/checkpoint.prev.json") &&
                     contains(everything, run(out) + "/checkpoint.json");
  EXPECT_TRUE(named) << everything;
  // Refused without touching the run: its logs are as they were.
  const bool untouched = readText(run(out) + "/log.jsonl") == logBefore;
  EXPECT_TRUE(untouched);
  recordFault("both rl checkpoints damaged (refused)", 1, named && untouched ? 1 : 0,
              untouched ? 0 : 1);
}

// After a fall-back to the previous checkpoint, the next checkpoint write fails at once (as a kill
// or a full disk would at that moment; injected by a folder in the way of checkpoint.json.tmp). The
// previous checkpoint must still be there: with space again the run ends as the undisturbed one.
TEST_F(RlCheckpointFaults, WriteFailureRightAfterAFallBackLosesNothing) {
  const std::string out = dir_->file("fail-after-fallback");
  copyTree(dir_->file("part"), out);
  const std::string checkpoint = run(out) + "/checkpoint.json";
  damageFile(checkpoint, textDamages()[3]);
  fs::create_directories(checkpoint + ".tmp");
  std::ostringstream log;
  RlOptions resume = syntheticRl(out, config_, log);
  resume.resume = true;
  const std::string error = errorOf([&] { runRl(resume); });
  const bool clear = contains(error, checkpoint + ".tmp");
  EXPECT_TRUE(clear) << error;
  fs::remove(checkpoint + ".tmp");
  const std::string again = errorOf([&] { runRl(resume); });
  const bool same = again == "(no error)" && curveOf(run(out)) == curveOf(run(dir_->file("whole")));
  EXPECT_TRUE(same) << again << "\n" << log.str();
  recordFault("rl checkpoint write fails right after a fall-back", 1, clear && same ? 1 : 0,
              same ? 0 : 1);
}

// ---- pretrain ----

class PretrainCheckpointFaults : public ::testing::Test {
 protected:
  // Built once: an undisturbed 40-step run and one stopped after step 27 (checkpoint.json at step
  // 20, checkpoint.prev.json at step 10).
  static void SetUpTestSuite() {
    dir_ = new TempFolder;
    writeDataSet(dir_->file("train.h5"), waveDataSet(300));
    config_ = writeJson(dir_->file("pretrain.json"), faultPretrainConfig());
    std::ostringstream log;
    runPretrain(pretrainOptions(dir_->file("train.h5"), dir_->file("straight"), config_, log));
    PretrainOptions part =
        pretrainOptions(dir_->file("train.h5"), dir_->file("part"), config_, log);
    part.stopAfterStep = 27;
    runPretrain(part);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static TempFolder* dir_;
  static std::string config_;
};
TempFolder* PretrainCheckpointFaults::dir_ = nullptr;
std::string PretrainCheckpointFaults::config_;

TEST_F(PretrainCheckpointFaults, DamagedNewestCheckpointFallsBackAndEndsAsTheUndisturbedRun) {
  const std::string referenceLoss = readText(dir_->file("straight/loss.jsonl"));
  const std::string referenceWeights = readText(dir_->file("straight/encoder.json"));
  ASSERT_FALSE(referenceWeights.empty());
  int runs = 0, survived = 0, lost = 0;
  for (const Damage& damage : checkpointDamages()) {
    SCOPED_TRACE(damage.name);
    const std::string out = dir_->file("damaged-" + std::to_string(runs));
    const std::string checkpoint = damagedCopy(dir_->file("part"), out, damage);
    ++runs;
    std::ostringstream log;
    PretrainOptions resume = pretrainOptions(dir_->file("train.h5"), out, "", log);
    resume.resume = true;
    const std::string error = errorOf([&] { runPretrain(resume); });
    const bool told = toldFallBack(log.str(), out);
    const bool same = error == "(no error)" && readText(out + "/loss.jsonl") == referenceLoss &&
                      readText(out + "/encoder.json") == referenceWeights;
    EXPECT_EQ(error, "(no error)");
    EXPECT_TRUE(told) << log.str();
    EXPECT_TRUE(same) << "the resumed run differs from the undisturbed one";
    // The damaged file is kept aside, and both checkpoints are good again.
    if (damage.name != "deleted") {
      EXPECT_TRUE(fs::exists(checkpoint + ".damaged"));
    }
    EXPECT_NO_THROW(
        readCheckpointFile(out + "/checkpoint.prev.json", "perceptfoam pretrain checkpoint v1"));
    survived += told && same;
    lost += !same;
  }
  recordFault("damaged pretrain checkpoint.json (6 kinds)", runs, survived, lost);
}

TEST_F(PretrainCheckpointFaults, BothCheckpointsDamagedIsRefusedNamingThem) {
  const std::string out = dir_->file("both");
  copyTree(dir_->file("part"), out);
  damageFile(out + "/checkpoint.json", textDamages()[3]);
  damageFile(out + "/checkpoint.prev.json", textDamages()[4]);
  const std::string lossBefore = readText(out + "/loss.jsonl");
  std::ostringstream log;
  PretrainOptions resume = pretrainOptions(dir_->file("train.h5"), out, "", log);
  resume.resume = true;
  const std::string error = errorOf([&] { runPretrain(resume); });
  const bool named = contains(error, out + "/checkpoint.json: not valid JSON") &&
                     contains(error, out + "/checkpoint.prev.json: checksum mismatch");
  EXPECT_TRUE(named) << error;
  const bool untouched = readText(out + "/loss.jsonl") == lossBefore;
  EXPECT_TRUE(untouched);
  recordFault("both pretrain checkpoints damaged (refused)", 1, named && untouched ? 1 : 0,
              untouched ? 0 : 1);
}

TEST_F(PretrainCheckpointFaults, WriteFailureRightAfterAFallBackLosesNothing) {
  const std::string out = dir_->file("fail-after-fallback");
  copyTree(dir_->file("part"), out);
  const std::string checkpoint = out + "/checkpoint.json";
  damageFile(checkpoint, textDamages()[3]);
  fs::create_directories(checkpoint + ".tmp");
  std::ostringstream log;
  PretrainOptions resume = pretrainOptions(dir_->file("train.h5"), out, "", log);
  resume.resume = true;
  const std::string error = errorOf([&] { runPretrain(resume); });
  const bool clear = contains(error, checkpoint + ".tmp");
  EXPECT_TRUE(clear) << error;
  fs::remove(checkpoint + ".tmp");
  const std::string again = errorOf([&] { runPretrain(resume); });
  const bool same =
      again == "(no error)" &&
      readText(out + "/loss.jsonl") == readText(dir_->file("straight/loss.jsonl")) &&
      readText(out + "/encoder.json") == readText(dir_->file("straight/encoder.json"));
  EXPECT_TRUE(same) << again << "\n" << log.str();
  recordFault("pretrain checkpoint write fails right after a fall-back", 1, clear && same ? 1 : 0,
              same ? 0 : 1);
}

// ---- perceive ----

// Built once: an encoder pretrained on the wave, an undisturbed perceive run of 40 steps and one
// stopped after step 27 (checkpoint.json at step 20, checkpoint.prev.json at step 10).
class PerceiveCheckpointFaults : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempFolder;
    writeDataSet(dir_->file("train.h5"), waveDataSet(300));
    writeDataSet(dir_->file("test1.h5"), waveDataSet(120, 2.1));
    std::ostringstream log;
    runPretrain(pretrainOptions(dir_->file("train.h5"), dir_->file("pre"),
                                writeJson(dir_->file("pretrain.json"), faultPretrainConfig()),
                                log));
    config_ = writeJson(dir_->file("perceive.json"), {{"window", 8},
                                                      {"labelLag", 4},
                                                      {"batchSize", 16},
                                                      {"chunks", 2},
                                                      {"steps", 40},
                                                      {"evalEvery", 10},
                                                      {"checkpointEvery", 10},
                                                      {"evalStride", 2},
                                                      {"trainEvalWindows", 32},
                                                      {"seeds", 1}});
    runPerceive(options(dir_->file("straight"), log));
    PerceiveOptions part = options(dir_->file("part"), log);
    part.stopAfterStep = 27;
    runPerceive(part);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static PerceiveOptions options(const std::string& out, std::ostream& log) {
    PerceiveOptions o;
    o.train = dir_->file("train.h5");
    o.tests = {dir_->file("test1.h5")};
    o.pretrained = {{"pretrained", dir_->file("pre/encoder.json")}};
    o.out = out;
    o.configPath = config_;
    o.plot = false;
    o.progress = &log;
    return o;
  }
  static TempFolder* dir_;
  static std::string config_;
};
TempFolder* PerceiveCheckpointFaults::dir_ = nullptr;
std::string PerceiveCheckpointFaults::config_;

TEST_F(PerceiveCheckpointFaults, DamagedNewestCheckpointFallsBackAndEndsAsTheUndisturbedRun) {
  const std::vector<std::string> files = {"log.jsonl", "predictions.json", "pretrained_seed1.json",
                                          "baseline_seed1.json"};
  int runs = 0, survived = 0, lost = 0;
  for (const Damage& damage : checkpointDamages()) {
    SCOPED_TRACE(damage.name);
    const std::string out = dir_->file("damaged-" + std::to_string(runs));
    const std::string checkpoint = damagedCopy(dir_->file("part"), out, damage);
    ++runs;
    std::ostringstream log;
    PerceiveOptions resume = options(out, log);
    resume.resume = true;
    const std::string error = errorOf([&] { runPerceive(resume); });
    const bool told = toldFallBack(log.str(), out);
    bool same = error == "(no error)";
    for (const std::string& f : files)
      same = same && readText(out + "/" + f) == readText(dir_->file("straight/" + f));
    EXPECT_EQ(error, "(no error)");
    EXPECT_TRUE(told) << log.str();
    EXPECT_TRUE(same) << "the resumed run differs from the undisturbed one";
    if (damage.name != "deleted") {
      EXPECT_TRUE(fs::exists(checkpoint + ".damaged"));
    }
    survived += told && same;
    lost += !same;
  }
  recordFault("damaged perceive checkpoint.json (6 kinds)", runs, survived, lost);
}

}  // namespace
}  // namespace perceptfoam
