// `driver perceive`: the obstacle-perception task of docs/paper.md section 5, and the other
// perception targets a data set's columns give (config `target`).
//
// A window of w frames (default 100 = 10 time units) of raw pressures estimates the target at the
// window's last frame minus labelLag frames (default: the obstacle's y 10 units before the
// window's end). Agents are trained identically - same head initialisation, same batches in the
// same order, same optimiser - and differ only in the encoder + GRU: each pretrained agent starts
// from a weights file of `driver pretrain`, "baseline" from the random initialisation of the same
// seed. Labels may be limited to the first labelUnits of the training set (a label budget), whose
// last validationFraction selects the step that is reported. Every agent is scored on every test
// set at every evaluation step. RUN/ receives
//   log.jsonl         one line per (evaluation step, agent, seed)
//   summary.json      per agent and seed: the test MSE at the step selected on validation and
//                     the minimum over training (+ steps); means and spreads over seeds; the
//                     ratios baseline / pretrained
//   predictions.json  inferred vs real target on each test set at each agent's selected step
//   <agent>_seed<k>.json  final weights of each agent
//   manifest.json     config, seeds, versions, git revision, data sets (and every resume)
//   errors.png, trajectories.png   tools/plot_perceive.py
//   checkpoint.json   while it runs (checkpointEvery): `--resume` continues a killed run and
//                     writes the same log.jsonl, predictions.json and weights, bit for bit, as
//                     one never stopped; removed once the run's final files are written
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
  std::string target = "obstacle_y";
  bool standardiseLabels = false;
  double labelUnits = 0;  // 0: the whole training set is labelled
  double validationFraction = 0;
  std::vector<int> head = {1};
  std::string headActivation = "relu";
  int batchSize = 64;
  int chunks = 8;
  int steps = 2000;
  double learningRate = 1e-3;
  double encoderLearningRate = 0;  // 0: learningRate
  double weightDecay = 0;
  double gradClip = 1.0;
  bool trainEncoder = true;
  int evalEvery = 50;
  int evalStride = 1;
  int trainEvalWindows = 1024;
  int checkpointEvery = 500;
  int seeds = 3;
  std::uint64_t seed = 1;
  int threads = 1;

  nlohmann::json toJson() const;
};

PerceiveConfig parsePerceiveConfig(const nlohmann::json& j, const std::string& source);
PerceiveConfig loadPerceiveConfig(const std::string& path);
// The field table: parsing, toJson, --help-config and docs/config.md come from it.
const ConfigSchema<PerceiveConfig>& perceiveConfigSchema();

// A pretrained agent: its name in the logs (e.g. "pretrained", "h10") and its weights file.
struct PretrainedAgent {
  std::string name;
  std::string weights;
};

// `--pretrained` values: "FILE" (the agent "pretrained") or "NAME=FILE". Throws TrainingError on
// an empty or repeated name, or the name "baseline".
std::vector<PretrainedAgent> parsePretrainedAgents(const std::vector<std::string>& values);

struct PerceiveOptions {
  std::string train;
  std::vector<std::string> tests;
  std::vector<PretrainedAgent> pretrained;  // empty: baseline only
  std::string out;
  std::string configPath;
  int seeds = 0;  // > 0 overrides the config
  bool plot = true;
  std::vector<std::string> commandLine;
  std::ostream* progress = nullptr;  // nullptr: std::cerr
  bool resume = false;               // continue from RUN/checkpoint.json
  // Testing aid: stop after this training step, counted over the seeds one after the other
  // (seed k's step s is k * steps + s), as if killed: no final files.
  long long stopAfterStep = -1;
  // A probe (trainEncoder false) computes its windows' hidden states once, a fraction of the work;
  // its log agrees to float rounding with false, which computes them at every step (as before).
  bool freezeProbeFeatures = true;
};

struct PerceiveAgentResult {
  std::vector<double> minTestMse;  // per seed: the minimum over training (the paper's figure)
  std::vector<int> minStep;
  // per seed: at the step of minimum validation MSE (without validation: the minimum's step)
  std::vector<double> selectedTestMse;
  std::vector<int> selectedStep;
  std::vector<double> finalTrainMse;
  double mean = 0, spread = 0;  // of minTestMse over seeds (spread: sample standard deviation)
};

struct PerceiveResult {
  std::map<std::string, PerceiveAgentResult> agents;  // the pretrained agents' names, "baseline"
  double ratio = 0;  // mean baseline / mean first pretrained agent (0 without one)
  double wallSeconds = 0;
  bool finished = false;  // false after stopAfterStep
};

PerceiveResult runPerceive(const PerceiveOptions& options);

}  // namespace perceptfoam
