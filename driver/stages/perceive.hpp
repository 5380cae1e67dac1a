// `driver perceive`: the obstacle-perception task of docs/paper.md section 5.
//
// A window of w frames (default 100 = 10 time units) of raw pressures estimates the obstacle's y
// at the window's last frame minus labelLag frames (default 100 = 10 units before the window's
// end). Two agents are trained identically - same head initialisation, same batches in the same
// order, same optimiser - and differ only in the encoder + GRU: "pretrained" starts from the
// weights file of `driver pretrain`, "baseline" from the random initialisation of the same seed.
// Both are scored on every test set at every evaluation step. RUN/ receives
//   log.jsonl         one line per (evaluation step, agent, seed)
//   summary.json      per agent and seed: minimum mean test MSE (+ step, RMSE); mean and spread
//                     over seeds; the ratio baseline / pretrained
//   predictions.json  inferred vs real obstacle y on each test set at each agent's best step
//   <agent>_seed<k>.json  final weights of each agent
//   manifest.json     config, seeds, versions, git revision, data sets
//   errors.png, trajectories.png   tools/plot_perceive.py
#pragma once

#include <cstdint>
#include <iosfwd>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/core/config_schema.hpp"

namespace perceptfoam {

struct PerceiveConfig {
  int window = 100;
  int labelLag = 100;
  std::vector<int> head = {1};
  std::string headActivation = "relu";
  int batchSize = 64;
  int chunks = 8;
  int steps = 2000;
  double learningRate = 1e-3;
  double weightDecay = 0;
  double gradClip = 1.0;
  bool trainEncoder = true;
  int evalEvery = 50;
  int evalStride = 1;
  int trainEvalWindows = 1024;
  int seeds = 3;
  std::uint64_t seed = 1;
  int threads = 1;

  nlohmann::json toJson() const;
};

PerceiveConfig parsePerceiveConfig(const nlohmann::json& j, const std::string& source);
PerceiveConfig loadPerceiveConfig(const std::string& path);
// The field table: parsing, toJson, --help-config and docs/config.md come from it.
const ConfigSchema<PerceiveConfig>& perceiveConfigSchema();

struct PerceiveOptions {
  std::string train;
  std::vector<std::string> tests;
  std::string pretrained;  // empty: baseline only
  std::string out;
  std::string configPath;
  int seeds = 0;  // > 0 overrides the config
  bool plot = true;
  std::vector<std::string> commandLine;
  std::ostream* progress = nullptr;  // nullptr: std::cerr
};

struct PerceiveAgentResult {
  std::vector<double> minTestMse;  // per seed
  std::vector<int> minStep;
  std::vector<double> finalTrainMse;
  double mean = 0, spread = 0;  // over seeds (spread: sample standard deviation)
};

struct PerceiveResult {
  std::map<std::string, PerceiveAgentResult> agents;  // "pretrained", "baseline"
  double ratio = 0;  // mean baseline / mean pretrained (0 without a pretrained agent)
  double wallSeconds = 0;
};

PerceiveResult runPerceive(const PerceiveOptions& options);

}  // namespace perceptfoam
