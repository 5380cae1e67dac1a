// `driver pretrain`: the self-supervised pretraining of docs/paper.md section 4 on a data set.
//
// Windows of w frames predict z_{t+1}, z_{t+2} (loss -(cos1 + cos2)), targets through
// stop-gradient (default), full gradient, or an EMA copy of the encoder. The last
// validationFraction of the series (in time) is held out; no window crosses the split. The input
// standardisation is fitted on the training split and stored in the model. RUN/ receives
//   encoder.json      the learning module's weights file (PyTorch state_dict layout)
//   loss.jsonl        one line per logEvery steps (see docs/pretrain-perceive.md)
//   checkpoint.json   (+ checkpoint.prev.json) resumable state, written atomically
//   manifest.json     config, seed, versions, git revision, data set
//   summary.json      final losses, wall time, speed
//   loss.png          tools/plot_pretrain.py
// A resumed run (--resume) writes the same loss.jsonl, bit for bit, as one that was never stopped.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/core/config_schema.hpp"
#include "learning/pretrain.h"

namespace perceptfoam {

struct PretrainConfig {
  int window = 100;
  int horizon = 1;  // frames from h_t to z_{t+h} and on to z_{t+2h} (paper: 1)
  int batchSize = 128;
  int chunks = 4;
  int steps = 3000;
  double learningRate = 1e-3;
  std::string lrSchedule = "constant";
  int warmupSteps = 0;
  double weightDecay = 0;
  double gradClip = 1.0;
  std::string target = "stop_gradient";
  double emaDecay = 0.99;
  double validationFraction = 0.1;
  int validationWindows = 1024;
  int logEvery = 50;
  int checkpointEvery = 500;
  std::uint64_t seed = 1;
  bool perTapStandardisation = false;
  int threads = 1;

  nlohmann::json toJson() const;
};

// Parses a config object (every field optional); errors name `source` and the field.
PretrainConfig parsePretrainConfig(const nlohmann::json& j, const std::string& source);
PretrainConfig loadPretrainConfig(const std::string& path);
// The field table: parsing, toJson, --help-config and docs/config.md come from it.
const ConfigSchema<PretrainConfig>& pretrainConfigSchema();

struct PretrainOptions {
  std::string data;        // train.h5
  std::string out;         // RUN folder
  std::string configPath;  // empty: defaults
  bool resume = false;
  bool plot = true;
  std::vector<std::string> commandLine;
  // Testing aid: return after this many steps as if killed (no final files). < 0: off.
  int stopAfterStep = -1;
  std::ostream* progress = nullptr;  // nullptr: std::cerr
};

struct PretrainResult {
  int steps = 0;
  bool finished = false;
  double trainLoss = 0, validationLoss = 0, collapse = 0;
  learning::PretrainStats validation;  // the last validation: cosines, persistence's beside them
  double wallSeconds = 0, stepsPerSecond = 0;
};

PretrainResult runPretrain(const PretrainOptions& options);

}  // namespace perceptfoam
