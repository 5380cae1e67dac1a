// `driver pretrain` and `driver perceive` on small synthetic data sets (no solver): a travelling
// wave round the cylinder whose shape carries a synthetic obstacle position `delay` frames late,
// the way the wake carries the obstacle's position to the agent.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>

#include "driver/core/array_file.hpp"
#include "driver/core/dataset.hpp"
#include "driver/core/process.hpp"
#include "driver/stages/infer.hpp"
#include "driver/stages/perceive.hpp"
#include "driver/stages/pretrain.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/state_dict.h"
#include "tests/driver/stage_inputs.hpp"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

using nlohmann::json;

void writeWave(const std::string& path, int frames, double phase, int delay = 4,
               size_t taps = 200) {
  writeDataSet(path, waveDataSet(frames, phase, delay, taps));
}

std::string writeConfig(const TempFolder& folder, const std::string& name, const json& config) {
  writeText(folder.file(name), config.dump());
  return folder.file(name);
}

bool havePlotting() {
  return captureOutput({PERCEPTFOAM_TEST_PYTHON, "-c", "import matplotlib, numpy"}, 60).has_value();
}

TEST(Pretrain, LossesFiniteAndFallingWeightsLoadBack) {
  TempFolder folder;
  writeWave(folder.file("train.h5"), 400, 0.3);
  json config = tinyPretrainConfig();
  config["steps"] = 60;
  std::ostringstream log;
  PretrainOptions o = pretrainOptions(folder.file("train.h5"), folder.file("run"),
                                      writeConfig(folder, "pretrain.json", config), log);
  o.plot = havePlotting();
  const PretrainResult r = runPretrain(o);
  EXPECT_TRUE(r.finished);
  EXPECT_EQ(r.steps, 60);
  const auto lines = readJsonLines(folder.file("run/loss.jsonl"));
  ASSERT_EQ(lines.size(), 13u);
  EXPECT_TRUE(lines.front()["train_loss"].is_null());  // step 0: the untrained network
  double lowestVal = 2;
  for (size_t i = 1; i < lines.size(); ++i) {
    const json& l = lines[i];
    lowestVal = std::min(lowestVal, l["val_loss"].get<double>());
    for (const char* key :
         {"train_loss", "val_loss", "collapse", "lr", "val_collapse", "grad_norm"})
      EXPECT_TRUE(std::isfinite(l.at(key).get<double>())) << key << " at step " << l["step"];
    EXPECT_GE(l["train_loss"].get<double>(), -2.0);
    EXPECT_LE(l["train_loss"].get<double>(), 2.0);
  }
  EXPECT_EQ(lines.front()["step"], 0);
  EXPECT_EQ(lines[1]["step"], 5);
  EXPECT_EQ(lines.back()["step"], 60);
  // Falling: the held-out loss ends well below the untrained network's, and gets near -2
  // (cosines near 1: the wave's next frames are predictable).
  const double untrained = lines.front()["val_loss"].get<double>();
  EXPECT_LT(lines.back()["val_loss"].get<double>(), untrained - 0.5) << log.str();
  EXPECT_LT(lowestVal, -1.5) << log.str();
  EXPECT_LT(lines.back()["train_loss"].get<double>(), lines[1]["train_loss"].get<double>());
  // The weights file loads back into a network that computes the same thing as the trained one.
  const auto net = learning::load_perception_net<float>(folder.file("run/encoder.json"));
  EXPECT_TRUE(net.has_head("head1"));
  EXPECT_TRUE(net.has_head("head2"));
  const json ck = learning::read_json_file(folder.file("run/checkpoint.json"));
  EXPECT_EQ(ck["step"], 60);
  json weights = learning::read_json_file(folder.file("run/encoder.json"));
  EXPECT_EQ(weights["meta"]["checksum"], learning::weights_checksum(weights));
  weights["meta"].erase("checksum");  // the file's own; the checkpoint has one for all of it
  EXPECT_EQ(ck["net"], weights);
  const json manifest = learning::read_json_file(folder.file("run/manifest.json"));
  EXPECT_EQ(manifest["config"]["window"], 8);
  EXPECT_EQ(manifest["data"]["trainFrames"], 320);
  EXPECT_EQ(manifest["data"]["validationFrames"], 80);
  EXPECT_TRUE(manifest.contains("git"));
  EXPECT_NE(log.str().find("ETA"), std::string::npos);
  if (o.plot) {
    EXPECT_TRUE(std::filesystem::exists(folder.file("run/loss.png"))) << log.str();
  }
}

// horizon h: the targets are z_{t+h}, z_{t+2h}. The wave is still predictable that far ahead, so
// the loss falls; the manifest and the progress line record h.
TEST(Pretrain, HorizonPredictsFartherFramesAndIsRecorded) {
  TempFolder folder;
  writeWave(folder.file("train.h5"), 400, 0.3);
  json config = tinyPretrainConfig();
  config["steps"] = 60;
  config["horizon"] = 5;
  std::ostringstream log;
  runPretrain(pretrainOptions(folder.file("train.h5"), folder.file("run"),
                              writeConfig(folder, "pretrain.json", config), log));
  const auto lines = readJsonLines(folder.file("run/loss.jsonl"));
  ASSERT_EQ(lines.size(), 13u);
  EXPECT_LT(lines.back()["val_loss"].get<double>(), lines.front()["val_loss"].get<double>() - 0.3)
      << log.str();
  const json manifest = learning::read_json_file(folder.file("run/manifest.json"));
  EXPECT_EQ(manifest["config"]["horizon"], 5);
  EXPECT_NE(log.str().find("window 8, horizon 5"), std::string::npos) << log.str();
}

// Run 40 steps straight; or stop at 27 (checkpoint at 20, log lines to 25 as a kill would leave
// them) and resume: the loss log and the weights are the same bytes.
TEST(Pretrain, KilledAndResumedRunEqualsUninterruptedBitForBit) {
  for (const char* target : {"stop_gradient", "ema"}) {
    SCOPED_TRACE(target);
    TempFolder folder;
    writeWave(folder.file("train.h5"), 300, 0.7);
    json config = tinyPretrainConfig();
    config["target"] = target;
    config["lrSchedule"] = "cosine";
    config["warmupSteps"] = 3;
    const std::string cfg = writeConfig(folder, "pretrain.json", config);
    std::ostringstream log;
    runPretrain(pretrainOptions(folder.file("train.h5"), folder.file("straight"), cfg, log));

    PretrainOptions first =
        pretrainOptions(folder.file("train.h5"), folder.file("resumed"), cfg, log);
    first.stopAfterStep = 27;
    const PretrainResult killed = runPretrain(first);
    EXPECT_FALSE(killed.finished);
    EXPECT_EQ(readJsonLines(folder.file("resumed/loss.jsonl")).size(), 6u);  // steps 0, 5, ..., 25
    EXPECT_FALSE(std::filesystem::exists(folder.file("resumed/encoder.json")));
    PretrainOptions again =
        pretrainOptions(folder.file("train.h5"), folder.file("resumed"), "", log);
    again.resume = true;
    EXPECT_TRUE(runPretrain(again).finished);

    const std::string straight = readText(folder.file("straight/loss.jsonl"));
    EXPECT_EQ(std::count(straight.begin(), straight.end(), '\n'), 9);
    EXPECT_EQ(readText(folder.file("resumed/loss.jsonl")), straight);
    EXPECT_EQ(readText(folder.file("resumed/encoder.json")),
              readText(folder.file("straight/encoder.json")));
    EXPECT_TRUE(std::filesystem::exists(folder.file("resumed/checkpoint.prev.json")));
    EXPECT_EQ(learning::read_json_file(folder.file("resumed/manifest.json"))["resumes"].size(), 1u);
  }
}

TEST(Pretrain, ResumeChecksItsInputs) {
  TempFolder folder;
  writeWave(folder.file("train.h5"), 300, 0.7);
  writeWave(folder.file("other.h5"), 300, 1.7);
  const std::string cfg = writeConfig(folder, "pretrain.json", tinyPretrainConfig());
  std::ostringstream log;
  PretrainOptions o = pretrainOptions(folder.file("train.h5"), folder.file("run"), cfg, log);
  o.stopAfterStep = 12;
  runPretrain(o);
  // A fresh run must not overwrite a resumable one.
  EXPECT_NE(
      errorOf([&] { runPretrain(o); }).find("already holds a checkpoint (pretrain); pass --resume"),
      std::string::npos);
  o.resume = true;
  o.data = folder.file("other.h5");
  EXPECT_NE(errorOf([&] { runPretrain(o); }).find("not the data set the checkpoint was trained on"),
            std::string::npos);
  o.data = folder.file("train.h5");
  json changed = tinyPretrainConfig();
  changed["learningRate"] = 1e-2;
  o.configPath = writeConfig(folder, "changed.json", changed);
  EXPECT_NE(errorOf([&] {
              runPretrain(o);
            }).find("field 'learningRate' = 0.01 differs from the checkpoint's"),
            std::string::npos);
  o.out = folder.file("empty");
  EXPECT_NE(errorOf([&] { runPretrain(o); }).find("--resume needs a checkpoint.json"),
            std::string::npos);
}

TEST(Pretrain, ConfigErrorsNameFileFieldAndRange) {
  const auto error = [](const json& j) {
    return errorOf([&] { parsePretrainConfig(j, "pretrain.json"); });
  };
  EXPECT_EQ(error({{"window", 0}}),
            "pretrain.json: field 'window' = 0 is out of range [1, 100000]");
  EXPECT_EQ(error({{"learningRate", 0}}),
            "pretrain.json: field 'learningRate' = 0 is out of range (0, 1]");
  EXPECT_EQ(error({{"validationFraction", 0.95}}),
            "pretrain.json: field 'validationFraction' = 0.95 is out of range [0, 0.9]");
  EXPECT_EQ(error({{"window", 2.5}}), "pretrain.json: field 'window' must be an integer");
  EXPECT_EQ(error({{"horizon", 0}}),
            "pretrain.json: field 'horizon' = 0 is out of range [1, 10000]");
  EXPECT_EQ(error({{"target", "byol"}}),
            "pretrain.json: field 'target' = \"byol\" is not allowed (one of: stop_gradient, ema, "
            "full_gradient)");
  EXPECT_EQ(error({{"batchSize", 10}, {"chunks", 4}}),
            "pretrain.json: field 'batchSize' = 10 must be a multiple of 'chunks' = 4");
  EXPECT_EQ(error({{"logEvery", 7}}),
            "pretrain.json: field 'checkpointEvery' = 500 must be a multiple of 'logEvery' = 7");
  EXPECT_EQ(error({{"seed", -1}}),
            "pretrain.json: field 'seed' = -1 is out of range (integer >= 0)");
  EXPECT_NE(error({{"windw", 10}})
                .find("pretrain.json: unknown field 'windw' (allowed: window, horizon, batchSize"),
            std::string::npos);
  EXPECT_EQ(error(json::array()), "pretrain.json: the config must be a JSON object");
  EXPECT_EQ(parsePretrainConfig(json::object(), "x").toJson(), PretrainConfig{}.toJson());
  EXPECT_NE(pretrainConfigSchema().helpText().find("window (default 100; [1, 100000])"),
            std::string::npos);
  TempFolder folder;
  writeText(folder.file("bad.json"), "{\"window\": ");
  EXPECT_NE(
      errorOf([&] { loadPretrainConfig(folder.file("bad.json")); }).find(folder.file("bad.json")),
      std::string::npos);
}

TEST(Pretrain, BadDataSetsGiveErrorsNamingTheFile) {
  TempFolder folder;
  writeWave(folder.file("short.h5"), 60, 0.1);
  writeWave(folder.file("narrow.h5"), 60, 0.1, 4, 100);
  std::ostringstream log;
  const auto run = [&](const std::string& data, const json& config) {
    return errorOf([&] {
      runPretrain(pretrainOptions(data,
                                  folder.file("run_" + std::filesystem::path(data).stem().string()),
                                  writeConfig(folder, "c.json", config), log));
    });
  };
  EXPECT_EQ(run(folder.file("missing.h5"), json::object()),
            folder.file("missing.h5") + ": data set not found");
  // The network takes the data set's tap count (no literal 200): 100 taps train a 100-tap net.
  EXPECT_EQ(run(folder.file("narrow.h5"), {{"window", 8},
                                           {"steps", 4},
                                           {"batchSize", 8},
                                           {"chunks", 2},
                                           {"logEvery", 2},
                                           {"checkpointEvery", 4},
                                           {"validationFraction", 0}}),
            "(no error)");
  EXPECT_EQ(
      learning::load_perception_net<float>(folder.file("run_narrow/encoder.json")).encoder.taps(),
      100);
  EXPECT_EQ(
      run(folder.file("short.h5"), {{"window", 100}}),
      folder.file("short.h5") +
          ": a window of 100 frames plus 2 targets needs 102 frames, the training split has 54 (60 "
          "samples, validationFraction 0.1)");
  EXPECT_EQ(
      run(folder.file("short.h5"), {{"window", 8}, {"horizon", 30}}),
      folder.file("short.h5") +
          ": a window of 8 frames plus 2 targets 30 frames apart needs 68 frames, the training "
          "split has 54 (60 samples, validationFraction 0.1)");
  EXPECT_NE(run(folder.file("short.h5"), {{"window", 8}, {"validationFraction", 0.1}})
                .find("short.h5: the validation split has 6 frames, a window needs 10"),
            std::string::npos);
  writeText(folder.file("junk.h5"), "not hdf5");
  EXPECT_NE(run(folder.file("junk.h5"), json::object()).find("junk.h5"), std::string::npos);
}

json tinyPerceiveConfig() {
  return {{"window", 8},
          {"labelLag", 4},
          {"batchSize", 32},
          {"chunks", 4},
          {"steps", 60},
          {"evalEvery", 20},
          {"learningRate", 3e-3},
          {"evalStride", 2},
          {"trainEvalWindows", 128},
          {"seeds", 2}};
}

TEST(Perceive, BothAgentsLoggedAndTheirErrorFalls) {
  TempFolder folder;
  writeWave(folder.file("train.h5"), 500, 0.3);
  writeWave(folder.file("test1.h5"), 150, 2.1);
  writeWave(folder.file("test2.h5"), 150, 4.0);
  std::ostringstream log;
  runPretrain(pretrainOptions(folder.file("train.h5"), folder.file("pre"),
                              writeConfig(folder, "pretrain.json", tinyPretrainConfig()), log));
  PerceiveOptions o;
  o.train = folder.file("train.h5");
  o.tests = {folder.file("test1.h5"), folder.file("test2.h5")};
  o.pretrained = {{"pretrained", folder.file("pre/encoder.json")}};
  o.out = folder.file("perceive");
  o.configPath = writeConfig(folder, "perceive.json", tinyPerceiveConfig());
  o.progress = &log;
  o.plot = havePlotting();
  const PerceiveResult r = runPerceive(o);

  ASSERT_EQ(r.agents.size(), 2u);
  const auto lines = readJsonLines(folder.file("perceive/log.jsonl"));
  ASSERT_EQ(lines.size(), 2u * 2u * 4u);  // seeds x agents x (step 0, 20, 40, 60)
  std::map<std::string, int> perAgent;
  for (const json& l : lines) {
    ++perAgent[l["agent"].get<std::string>()];
    EXPECT_TRUE(l["test_mse"].contains("test1") && l["test_mse"].contains("test2"));
    const double mean =
        (l["test_mse"]["test1"].get<double>() + l["test_mse"]["test2"].get<double>()) / 2;
    EXPECT_DOUBLE_EQ(l["test_mse_mean"].get<double>(), mean);
    EXPECT_DOUBLE_EQ(l["test_rmse"]["test1"].get<double>(),
                     std::sqrt(l["test_mse"]["test1"].get<double>()));
    EXPECT_TRUE(std::isfinite(l["train_mse"].get<double>()));
  }
  EXPECT_EQ(perAgent["pretrained"], 8);
  EXPECT_EQ(perAgent["baseline"], 8);
  // The errors fall: each agent's best mean test error is well below its error before training.
  for (const auto& [name, agent] : r.agents) {
    ASSERT_EQ(agent.minTestMse.size(), 2u);
    for (size_t k = 0; k < 2; ++k) {
      double initial = 0, initialTrain = 0, finalTrain = 0;
      for (const json& l : lines)
        if (l["agent"] == name && l["seed"] == 1 + k) {
          if (l["step"] == 0) initial = l["test_mse_mean"], initialTrain = l["train_mse"];
          if (l["step"] == 60) finalTrain = l["train_mse"];
        }
      EXPECT_LT(agent.minTestMse[k], 0.5 * initial) << name << " seed " << k << "\n" << log.str();
      EXPECT_LT(finalTrain, 0.5 * initialTrain) << name << " seed " << k;
      EXPECT_GT(agent.minStep[k], 0);
    }
  }
  const json summary = learning::read_json_file(folder.file("perceive/summary.json"));
  EXPECT_DOUBLE_EQ(summary["ratioOfMeans"].get<double>(), r.ratio);
  EXPECT_DOUBLE_EQ(r.ratio, r.agents.at("baseline").mean / r.agents.at("pretrained").mean);
  const json predictions = learning::read_json_file(folder.file("perceive/predictions.json"));
  EXPECT_EQ(predictions["agents"]["baseline"].size(), 2u);
  EXPECT_EQ(predictions["agents"]["pretrained"][0]["prediction"]["test1"].size(),
            predictions["tests"]["test1"]["label_time"].size());
  // Identically trained agents differ only in their encoder + GRU: same head initialisation.
  const json p = learning::read_json_file(folder.file("perceive/pretrained_seed1.json"));
  EXPECT_TRUE(p.contains("perception.weight"));
  EXPECT_TRUE(std::filesystem::exists(folder.file("perceive/baseline_seed2.json")));
  if (o.plot) {
    EXPECT_TRUE(std::filesystem::exists(folder.file("perceive/errors.png"))) << log.str();
    EXPECT_TRUE(std::filesystem::exists(folder.file("perceive/trajectories.png"))) << log.str();
  }
}

// The log lines of one (agent, seed), in step order.
std::vector<json> linesOf(const std::vector<json>& lines, const std::string& agent, int seed) {
  std::vector<json> out;
  for (const json& l : lines)
    if (l["agent"] == agent && l["seed"] == seed) out.push_back(l);
  return out;
}

TEST(Perceive, LabelBudgetAndValidationSliceSelectTheReportedStep) {
  TempFolder folder;
  writeWave(folder.file("train.h5"), 500, 0.3);
  writeWave(folder.file("test1.h5"), 150, 2.1);
  PerceiveOptions o;
  o.train = folder.file("train.h5");
  o.tests = {folder.file("test1.h5")};
  o.out = folder.file("perceive");
  o.plot = false;
  std::ostringstream log;
  o.progress = &log;
  json config = tinyPerceiveConfig();
  config["labelUnits"] = 30;  // 300 of the 500 frames carry labels
  config["validationFraction"] = 0.2;
  config["steps"] = 80;
  config["evalEvery"] = 10;
  o.configPath = writeConfig(folder, "perceive.json", config);
  const PerceiveResult r = runPerceive(o);

  // The split in time: windows of 8 frames in [0, 240) train, windows in [240, 300) select.
  const json manifest = learning::read_json_file(folder.file("perceive/manifest.json"));
  EXPECT_EQ(manifest["train"]["labelledFrames"], 300);
  EXPECT_EQ(manifest["train"]["validationFrames"], 60);
  EXPECT_EQ(manifest["train"]["trainingWindows"], 233);   // starts 0 .. 232
  EXPECT_EQ(manifest["train"]["validationWindows"], 27);  // starts 240, 242, .. 292
  const auto lines = readJsonLines(folder.file("perceive/log.jsonl"));
  const PerceiveAgentResult& b = r.agents.at("baseline");
  for (int k = 0; k < 2; ++k) {
    const std::vector<json> mine = linesOf(lines, "baseline", 1 + k);
    ASSERT_EQ(mine.size(), 9u);  // steps 0, 10, .. 80
    size_t selected = 0, minimum = 0;
    for (size_t i = 0; i < mine.size(); ++i) {
      if (mine[i]["validation_mse"] < mine[selected]["validation_mse"]) selected = i;
      if (mine[i]["test_mse_mean"] < mine[minimum]["test_mse_mean"]) minimum = i;
    }
    EXPECT_EQ(b.selectedStep[size_t(k)], mine[selected]["step"].get<int>());
    EXPECT_DOUBLE_EQ(b.selectedTestMse[size_t(k)], mine[selected]["test_mse_mean"].get<double>());
    EXPECT_EQ(b.minStep[size_t(k)], mine[minimum]["step"].get<int>());
    EXPECT_DOUBLE_EQ(b.minTestMse[size_t(k)], mine[minimum]["test_mse_mean"].get<double>());
    EXPECT_GE(b.selectedTestMse[size_t(k)], b.minTestMse[size_t(k)]);
    EXPECT_LT(mine[selected]["validation_mse"].get<double>(),
              0.5 * mine[0]["validation_mse"].get<double>());  // it learned, on unseen windows
  }
  const json summary = learning::read_json_file(folder.file("perceive/summary.json"));
  EXPECT_DOUBLE_EQ(summary["agents"]["baseline"]["selectedTestMseMean"].get<double>(),
                   (b.selectedTestMse[0] + b.selectedTestMse[1]) / 2);

  config["labelUnits"] = 60;  // the set holds 50 units
  o.configPath = writeConfig(folder, "perceive.json", config);
  o.out = folder.file("perceive-60");  // (the finished run's folder refuses any fresh run)
  EXPECT_NE(errorOf([&] {
              runPerceive(o);
            }).find("perceive.json: field 'labelUnits' = 60 exceeds the 50 time units of"),
            std::string::npos);
}

// A pretrained encoder (returned: its weights file) on a wave train set, and a test set beside it.
std::string pretrainOnWaves(TempFolder& folder, std::ostringstream& log) {
  writeWave(folder.file("train.h5"), 400, 0.3);
  writeWave(folder.file("test1.h5"), 120, 2.1);
  runPretrain(pretrainOptions(folder.file("train.h5"), folder.file("pre"),
                              writeConfig(folder, "pretrain.json", tinyPretrainConfig()), log));
  return folder.file("pre/encoder.json");
}

// perceive on pretrainOnWaves' sets, without figures, one seed of the tiny config with `changes`;
// the agents and the output folder are the test's.
PerceiveOptions perceiveOnWaves(TempFolder& folder, std::ostringstream& log, const json& changes) {
  PerceiveOptions o;
  o.train = folder.file("train.h5");
  o.tests = {folder.file("test1.h5")};
  o.plot = false;
  o.progress = &log;
  json config = tinyPerceiveConfig();
  config["seeds"] = 1;
  config.update(changes);
  o.configPath = writeConfig(folder, "perceive.json", config);
  return o;
}

TEST(Perceive, PretrainedAgentsShareOneBaselineAndItsBatches) {
  TempFolder folder;
  std::ostringstream log;
  const std::string weights = pretrainOnWaves(folder, log);
  // encoderLearningRate 1e-12: the encoder and GRU stay as pretrained
  PerceiveOptions o = perceiveOnWaves(folder, log, {{"encoderLearningRate", 1e-12}});
  o.pretrained = parsePretrainedAgents({weights});
  o.out = folder.file("one");
  runPerceive(o);
  o.pretrained = parsePretrainedAgents({"h1=" + weights, "h10=" + weights});
  o.out = folder.file("two");
  const PerceiveResult r = runPerceive(o);
  ASSERT_EQ(r.agents.size(), 3u);

  const auto one = readJsonLines(folder.file("one/log.jsonl"));
  const auto two = readJsonLines(folder.file("two/log.jsonl"));
  EXPECT_EQ(linesOf(one, "baseline", 1), linesOf(two, "baseline", 1));  // the same baseline
  auto renamed = linesOf(one, "pretrained", 1);
  for (json& l : renamed) l["agent"] = "h1";
  EXPECT_EQ(renamed, linesOf(two, "h1", 1));  // each agent trains on the same batches
  for (json& l : renamed) l["agent"] = "h10";
  EXPECT_EQ(renamed, linesOf(two, "h10", 1));
  const json summary = learning::read_json_file(folder.file("two/summary.json"));
  EXPECT_DOUBLE_EQ(summary["ratios"]["h10"]["minimum"]["ofMeans"].get<double>(),
                   r.agents.at("baseline").mean / r.agents.at("h10").mean);

  // Two learning rates: the encoder barely moves at 1e-12, the head learns at 3e-3.
  const json before = learning::read_json_file(weights);
  const json after = learning::read_json_file(folder.file("two/h1_seed1.json"));
  const auto maxChange = [&](const std::string& key) {
    double m = 0;
    for (size_t i = 0; i < before[key]["data"].size(); ++i)
      m = std::max(
          m, std::abs(before[key]["data"][i].get<double>() - after[key]["data"][i].get<double>()));
    return m;
  };
  EXPECT_LT(maxChange("encoder.0.weight"), 1e-6);
  EXPECT_LT(maxChange("gru.weight_hh_l0"), 1e-6);
  EXPECT_LT(r.agents.at("h1").minTestMse[0],
            0.5 * linesOf(two, "h1", 1)[0]["test_mse_mean"].get<double>());

  EXPECT_NE(errorOf([&] { parsePretrainedAgents({"baseline=" + weights}); }).find("'baseline'"),
            std::string::npos);
  EXPECT_NE(errorOf([&] {
              parsePretrainedAgents({weights, weights});
            }).find("two --pretrained agents are named 'pretrained'"),
            std::string::npos);
}

// The probe (trainEncoder false) trains only its head, on hidden states it computes once: the
// pretrained encoder and GRU stay as they were to the bit, the head learns, and the run agrees
// with one that computes the states at every step to float rounding (the first evaluation, before
// any step, to the bit: it scores the same slices).
TEST(Perceive, AProbeTrainsOnlyItsHeadOnStatesComputedOnce) {
  TempFolder folder;
  std::ostringstream log;
  const std::string weights = pretrainOnWaves(folder, log);
  PerceiveOptions o = perceiveOnWaves(folder, log, {{"trainEncoder", false}});
  o.pretrained = parsePretrainedAgents({weights});
  o.out = folder.file("once");
  const PerceiveResult once = runPerceive(o);
  o.freezeProbeFeatures = false;
  o.out = folder.file("every-step");
  const PerceiveResult everyStep = runPerceive(o);

  const json before = learning::read_json_file(weights);
  const json after = learning::read_json_file(folder.file("once/pretrained_seed1.json"));
  int frozenTensors = 0;
  for (const auto& [key, tensor] : before.items())
    if (key.rfind("encoder.", 0) == 0 || key.rfind("gru.", 0) == 0) {
      EXPECT_EQ(tensor["data"], after[key]["data"]) << key;
      ++frozenTensors;
    }
  EXPECT_GE(frozenTensors, 12);
  const auto lines = readJsonLines(folder.file("once/log.jsonl"));
  const auto reference = readJsonLines(folder.file("every-step/log.jsonl"));
  ASSERT_EQ(lines.size(), reference.size());
  for (const std::string agent : {"pretrained", "baseline"}) {
    const auto mine = linesOf(lines, agent, 1), theirs = linesOf(reference, agent, 1);
    ASSERT_EQ(mine.size(), 4u);
    EXPECT_EQ(mine[0], theirs[0]) << agent;
    for (size_t i = 1; i < mine.size(); ++i)
      EXPECT_NEAR(mine[i]["test_mse_mean"].get<double>(), theirs[i]["test_mse_mean"].get<double>(),
                  1e-4 * theirs[i]["test_mse_mean"].get<double>())
          << agent << " at step " << mine[i]["step"];
    EXPECT_NEAR(once.agents.at(agent).minTestMse[0], everyStep.agents.at(agent).minTestMse[0],
                1e-4 * everyStep.agents.at(agent).minTestMse[0]);
  }
  EXPECT_LT(once.agents.at("pretrained").minTestMse[0],
            0.5 * linesOf(lines, "pretrained", 1)[0]["test_mse_mean"].get<double>());
}

// A run stopped twice, as a kill would (inside seed 1 after its checkpoint at step 30, with a log
// line past it; inside seed 2 before any checkpoint of it), and resumed each time writes the same
// log, predictions and weights, to the bit, as a run never stopped: a fine-tuned one with a
// validation slice, and a probe on frozen states selecting on the tests (no validation).
TEST(Perceive, KilledAndResumedRunEqualsUninterruptedBitForBit) {
  TempFolder folder;
  std::ostringstream log;
  const std::string weights = pretrainOnWaves(folder, log);
  const std::vector<json> variants = {{{"validationFraction", 0.2}, {"labelUnits", 30}},
                                      {{"trainEncoder", false}}};
  for (const json& variant : variants) {
    SCOPED_TRACE(variant.dump());
    json changes = {{"seeds", 2}, {"evalEvery", 10}, {"checkpointEvery", 30}};
    changes.update(variant);
    PerceiveOptions o = perceiveOnWaves(folder, log, changes);
    o.pretrained = parsePretrainedAgents({weights});
    o.out = folder.file("straight");
    std::filesystem::remove_all(o.out);
    ASSERT_TRUE(runPerceive(o).finished);

    o.out = folder.file("resumed");
    std::filesystem::remove_all(o.out);
    o.stopAfterStep = 47;  // seed 1: evaluated at 40, checkpoint at 30
    EXPECT_FALSE(runPerceive(o).finished);
    EXPECT_EQ(readJsonLines(folder.file("resumed/log.jsonl")).size(), 2u * 5u);  // 0, 10, .., 40
    EXPECT_TRUE(std::filesystem::exists(folder.file("resumed/checkpoint.json")));
    EXPECT_NE(errorOf([&] { runPerceive(o); }).find("already holds a checkpoint (perceive)"),
              std::string::npos);
    o.resume = true;
    o.stopAfterStep = 60 + 25;  // seed 2: evaluated at 20, no checkpoint since its start
    std::ostringstream resumedLog;
    o.progress = &resumedLog;
    EXPECT_FALSE(runPerceive(o).finished);
    o.progress = &log;
    // It went on from the checkpoint, not from the seed's start.
    EXPECT_NE(resumedLog.str().find("resuming " + o.out + " at seed 1 step 30"), std::string::npos)
        << resumedLog.str();
    EXPECT_EQ(resumedLog.str().find("seed 1 step 20/60"), std::string::npos) << resumedLog.str();
    EXPECT_NE(resumedLog.str().find("seed 1 step 40/60"), std::string::npos) << resumedLog.str();
    EXPECT_TRUE(std::filesystem::exists(folder.file("resumed/baseline_seed1.json")));
    o.stopAfterStep = -1;
    ASSERT_TRUE(runPerceive(o).finished);

    for (const char* name : {"log.jsonl", "predictions.json", "pretrained_seed1.json",
                             "baseline_seed1.json", "pretrained_seed2.json", "baseline_seed2.json"})
      EXPECT_EQ(readText(folder.file(std::string("resumed/") + name)),
                readText(folder.file(std::string("straight/") + name)))
          << name;
    json resumed = learning::read_json_file(folder.file("resumed/summary.json"));
    json straight = learning::read_json_file(folder.file("straight/summary.json"));
    for (const char* clock :
         {"wallSeconds", "evaluationSeconds", "trainingSeconds", "stepsPerSecond"})
      resumed.erase(clock), straight.erase(clock);
    EXPECT_EQ(resumed, straight);
    EXPECT_FALSE(std::filesystem::exists(folder.file("resumed/checkpoint.json")));
    EXPECT_EQ(learning::read_json_file(folder.file("resumed/manifest.json"))["resumes"].size(), 2u);
  }
}

// --resume refuses what would not continue the same run, naming why.
TEST(Perceive, ResumeChecksItsInputs) {
  TempFolder folder;
  std::ostringstream log;
  const std::string weights = pretrainOnWaves(folder, log);
  PerceiveOptions o = perceiveOnWaves(folder, log, {{"evalEvery", 10}, {"checkpointEvery", 10}});
  o.pretrained = parsePretrainedAgents({weights});
  o.out = folder.file("run");
  o.resume = true;
  EXPECT_NE(errorOf([&] { runPerceive(o); }).find("--resume needs a checkpoint.json"),
            std::string::npos);
  o.resume = false;
  o.stopAfterStep = 15;
  runPerceive(o);
  o.resume = true;
  o.stopAfterStep = -1;
  const std::string changed = perceiveOnWaves(folder, log, {{"evalEvery", 10}, {"steps", 90}})
                                  .configPath;  // rewrites perceive.json with 90 steps
  o.configPath = changed;
  EXPECT_NE(
      errorOf([&] { runPerceive(o); }).find("field 'steps' = 90 differs from the checkpoint's"),
      std::string::npos);
  o.configPath.clear();  // the checkpoint's config
  o.pretrained = parsePretrainedAgents({"h1=" + weights});
  EXPECT_NE(errorOf([&] { runPerceive(o); }).find("--pretrained names other agents"),
            std::string::npos);
  o.pretrained = parsePretrainedAgents({weights});
  writeWave(folder.file("test1.h5"), 120, 2.2);  // another test set under the same name
  EXPECT_NE(errorOf([&] { runPerceive(o); }).find("are not the data sets"), std::string::npos);
  writeWave(folder.file("test1.h5"), 120, 2.1);
  EXPECT_TRUE(runPerceive(o).finished);
}

// Every file of a folder (name -> contents), its lock file included.
std::map<std::string, std::string> folderContents(const std::string& dir) {
  std::map<std::string, std::string> files;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir))
    if (entry.is_regular_file())
      files[std::filesystem::relative(entry.path(), dir).string()] =
          readText(entry.path().string());
  return files;
}

// A finished run leaves its final files and no checkpoint (pretrain and rl keep theirs, which
// refuses a fresh run): a fresh run into its folder, with another config, is refused naming the
// folder and the way on, before it changes anything in it.
TEST(Perceive, AFreshRunRefusesAFinishedFolderAndChangesNothingInIt) {
  TempFolder folder;
  std::ostringstream log;
  const std::string weights = pretrainOnWaves(folder, log);
  PerceiveOptions o = perceiveOnWaves(folder, log, json::object());
  o.pretrained = parsePretrainedAgents({weights});
  o.out = folder.file("run");
  ASSERT_TRUE(runPerceive(o).finished);
  ASSERT_FALSE(std::filesystem::exists(folder.file("run/checkpoint.json")));
  const auto before = folderContents(o.out);
  ASSERT_TRUE(before.count("summary.json") && before.count("baseline_seed1.json"));

  o.pretrained.clear();  // another run: the baseline alone, two seeds
  o.configPath = perceiveOnWaves(folder, log, {{"seeds", 2}}).configPath;
  const std::string error = errorOf([&] { runPerceive(o); });
  EXPECT_EQ(error, o.out +
                       " holds the final files of a perceive run (summary.json) and no checkpoint "
                       "to resume; choose another --out, or delete " +
                       o.out + " to run it again");
  EXPECT_EQ(folderContents(o.out), before);

  // What is left of a run whose summary was never written (its weights) is refused too.
  std::filesystem::remove(folder.file("run/summary.json"));
  std::filesystem::remove(folder.file("run/predictions.json"));
  EXPECT_NE(errorOf([&] { runPerceive(o); }).find("a perceive run (baseline_seed1.json)"),
            std::string::npos);
  std::filesystem::remove_all(o.out);  // deleted: the same command runs
  EXPECT_TRUE(runPerceive(o).finished);
}

TEST(Perceive, EachTargetFollowsItsDefinitionAndIsLearned) {
  TempFolder folder;
  writeWave(folder.file("train.h5"), 600, 0.3);
  writeWave(folder.file("test1.h5"), 150, 2.1);
  const DataSet test = waveDataSet(150, 2.1);
  // Each target at frame f of the test set, from its definition (NaN where it has none).
  const auto expected = [&](const std::string& target, size_t f) {
    if (target == "obstacle_y") return test.obstacleY[f];
    if (target == "obstacle_cl") return test.obstacleCl[f];
    if (target == "obstacle_velocity")
      return (f == 0 || f + 1 >= test.size())
                 ? NAN
                 : (test.obstacleY[f + 1] - test.obstacleY[f - 1]) / 0.2;
    double sum = 0;  // agent_cd_forecast: the mean Cd of the 10 frames (1 unit) after f
    if (f + 10 >= test.size()) return double(NAN);
    for (size_t j = 1; j <= 10; ++j) sum += test.agentCd[f + j];
    return sum / 10;
  };
  for (const std::string target :
       {"obstacle_y", "obstacle_velocity", "obstacle_cl", "agent_cd_forecast"}) {
    PerceiveOptions o;
    o.train = folder.file("train.h5");
    o.tests = {folder.file("test1.h5")};
    o.out = folder.file(target);
    o.plot = false;
    std::ostringstream log;
    o.progress = &log;
    json config = tinyPerceiveConfig();
    config["target"] = target;
    config["labelLag"] = target == "agent_cd_forecast" ? 0 : 4;
    config["standardiseLabels"] = true;
    config["seeds"] = 1;
    config["steps"] = 150;
    config["evalEvery"] = 25;
    config["head"] = {16, 1};
    o.configPath = writeConfig(folder, target + ".json", config);
    runPerceive(o);

    const json predictions = learning::read_json_file(folder.file(target + "/predictions.json"));
    const json& t1 = predictions["tests"]["test1"];
    const std::vector<double> labels =
        target == "obstacle_y" ? std::vector<double>() : t1["label"].get<std::vector<double>>();
    const std::vector<double> times = t1["label_time"];
    ASSERT_FALSE(times.empty()) << target;
    for (size_t i = 0; i < times.size(); ++i) {
      const size_t f = size_t(std::lround((times[i] - 50.0) / 0.1));
      const double want = expected(target, f);
      ASSERT_TRUE(std::isfinite(want)) << target << " scored a window without a label";
      if (!labels.empty()) {
        EXPECT_NEAR(labels[i], want, 1e-5 * (1 + std::abs(want))) << target;
      }
    }
    const json summary = learning::read_json_file(folder.file(target + "/summary.json"));
    EXPECT_EQ(summary["target"]["name"], target);
    // Learned: the training error (in the target's units) is well under that of predicting the
    // training labels' mean, their variance. (Whether it carries over to another phase of the
    // signal is the perception study's question, not this test's.)
    const double labelStd = summary["target"]["labelStd"];
    EXPECT_GT(labelStd, 0.01) << target;
    // The weights carry the labels' standardisation; infer writes the head in the labels' units.
    const std::string weights = folder.file(target + "/baseline_seed1.json");
    const json w = learning::read_json_file(weights);
    ASSERT_TRUE(w.contains("label_mean") && w.contains("label_std")) << target;
    EXPECT_EQ(w["label_mean"]["shape"], json::array({1}));
    EXPECT_FLOAT_EQ(w["label_mean"]["data"][0].get<float>(),
                    summary["target"]["labelMean"].get<float>());
    EXPECT_FLOAT_EQ(w["label_std"]["data"][0].get<float>(), float(labelStd));
    const auto net = learning::load_perception_net<float>(weights);
    InferOptions io;
    io.weights = weights, io.data = folder.file("test1.h5"), io.out = folder.file("infer.h5");
    io.window = config["window"].get<int>(), io.stride = 7;
    runInfer(io);
    const ArrayFile f = readArrayFile(io.out, {"window_start", "heads/perception"});
    const Series series = loadSeries(io.data, 200);
    for (size_t i : {size_t(0), size_t(5)}) {
      const auto batch = learning::make_window_batch(
          series.p, std::vector<int>{int(f.at("window_start").values[i])}, io.window);
      const float standardised = net.head_infer("perception", net.hidden_infer(batch))(0, 0);
      EXPECT_NEAR(f.at("heads/perception").values[i],
                  standardised * float(labelStd) + summary["target"]["labelMean"].get<float>(),
                  1e-5 * (1 + labelStd))
          << target;
    }
    EXPECT_LT(summary["agents"]["baseline"]["finalTrainMseMean"].get<double>(),
              0.5 * labelStd * labelStd)
        << target << "\n"
        << log.str();
  }
}

TEST(Infer, WritesWhatTheLibraryComputesForEveryWindowAndFrame) {
  TempFolder folder;
  writeWave(folder.file("train.h5"), 300, 0.3);
  writeWave(folder.file("narrow.h5"), 60, 0.1, 4, 100);
  std::ostringstream log;
  runPretrain(pretrainOptions(folder.file("train.h5"), folder.file("pre"),
                              writeConfig(folder, "pretrain.json", tinyPretrainConfig()), log));
  InferOptions o;
  o.weights = folder.file("pre/encoder.json");
  o.data = folder.file("train.h5");
  o.out = folder.file("out.h5");
  o.window = 8;
  o.stride = 3;
  const InferResult r = runInfer(o);
  EXPECT_EQ(r.windows, 98);  // starts 0, 3, .. 291
  EXPECT_EQ(r.heads, (std::vector<std::string>{"head1", "head2"}));

  const ArrayFile f = readArrayFile(
      o.out, {"time", "window_start", "h", "heads/head1", "heads/head2", "z", "frame_time"});
  EXPECT_EQ(f.format, "perceptfoam inference v1");
  EXPECT_EQ(f.manifest["weights"], o.weights);
  EXPECT_EQ(f.at("h").rows, 98u);
  EXPECT_EQ(f.at("h").cols, 64u);
  EXPECT_EQ(f.at("heads/head1").cols, 50u);
  EXPECT_EQ(f.at("z").rows, 300u);
  // Against the library, one window (or frame) at a time.
  const auto net = learning::load_perception_net<float>(o.weights);
  const Series series = loadSeries(o.data, 200);
  for (size_t i : {size_t(0), size_t(41), size_t(97)}) {
    const int start = int(f.at("window_start").values[i]);
    EXPECT_EQ(start, int(3 * i));
    EXPECT_DOUBLE_EQ(f.at("time").values[i], series.time[size_t(start + 7)]);
    const auto batch = learning::make_window_batch(series.p, std::vector<int>{start}, 8);
    const learning::Mat<float> h = net.hidden_infer(batch);
    const learning::Mat<float> y = net.head_infer("head2", h);
    for (long k = 0; k < 64; ++k)
      EXPECT_NEAR(f.at("h").values[i * 64 + size_t(k)], h(k, 0), 1e-6) << "window " << i;
    for (long k = 0; k < 50; ++k)
      EXPECT_NEAR(f.at("heads/head2").values[i * 50 + size_t(k)], y(k, 0), 1e-6);
  }
  const learning::Mat<float> z = net.encoder.infer(series.p.middleCols(123, 1));
  for (long k = 0; k < 50; ++k) EXPECT_NEAR(f.at("z").values[123 * 50 + size_t(k)], z(k, 0), 1e-6);

  o.data = folder.file("narrow.h5");
  EXPECT_NE(errorOf([&] { runInfer(o); }).find("narrow.h5: pressure 'p' has 100 taps"),
            std::string::npos);
  o.data = folder.file("train.h5");
  o.window = 400;
  EXPECT_EQ(errorOf([&] { runInfer(o); }),
            folder.file("train.h5") + ": has 300 samples, a window needs 400");
  o.weights = folder.file("nope.json");
  EXPECT_EQ(errorOf([&] { runInfer(o); }), folder.file("nope.json") + ": weights file not found");
}

TEST(Perceive, BadInputGivesErrorsNamingTheFile) {
  TempFolder folder;
  writeWave(folder.file("train.h5"), 200, 0.3);
  writeWave(folder.file("test1.h5"), 30, 2.1);
  PerceiveOptions o;
  o.train = folder.file("train.h5");
  o.tests = {folder.file("test1.h5")};
  o.out = folder.file("perceive");
  o.plot = false;
  std::ostringstream log;
  o.progress = &log;
  o.configPath = writeConfig(folder, "c.json", {{"window", 40}, {"labelLag", 4}});
  EXPECT_EQ(
      errorOf([&] { runPerceive(o); }),
      folder.file("test1.h5") +
          ": has 30 samples; a window of 40 frames with its label 4 frames before the window's end "
          "needs at least 40");
  o.configPath = writeConfig(folder, "c.json", {{"window", 8}, {"labelLag", 60}});
  EXPECT_NE(errorOf([&] { runPerceive(o); })
                .find("test1.h5: has 30 samples; a window of 8 frames with its "
                      "label 60 frames before the window's end needs at least 61"),
            std::string::npos);
  o.configPath = "";
  o.tests = {folder.file("test9.h5")};
  EXPECT_EQ(errorOf([&] { runPerceive(o); }), folder.file("test9.h5") + ": data set not found");
  o.tests = {folder.file("test1.h5")};
  o.pretrained = {{"pretrained", folder.file("nope/encoder.json")}};
  EXPECT_EQ(errorOf([&] { runPerceive(o); }),
            folder.file("nope/encoder.json") + ": pretrained weights file not found");
  EXPECT_EQ(errorOf([&] {
              parsePerceiveConfig({{"head", {32, 2}}}, "p.json");
            }),
            "p.json: field 'head' = [32,2] must end with 1 (the target)");
  EXPECT_EQ(errorOf([&] {
              parsePerceiveConfig({{"head", {0, 1}}}, "p.json");
            }),
            "p.json: field 'head[0]' = 0 is out of range [1, 4096]");
  EXPECT_EQ(errorOf([&] {
              parsePerceiveConfig({{"evalEvery", 0}}, "p.json");
            }),
            "p.json: field 'evalEvery' = 0 is out of range [1, 100000000]");
}

}  // namespace
}  // namespace perceptfoam
