// Small inputs of the learning stages for the fault tests: a synthetic data set, tiny pretrain and
// rl configs (the rl runs use the synthetic environment: no solver), and reading their results.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "driver/dataset.hpp"
#include "driver/pretrain.hpp"
#include "driver/rl.hpp"
#include "driver/training_common.hpp"
#include "learning/rng.h"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace faults {

using nlohmann::json;

// A travelling wave round the cylinder carrying a synthetic obstacle position (as in
// tests/driver/learning_stages_test.cpp), `frames` samples 0.1 apart.
inline DataSet waveDataSet(int frames, double phase = 0.3, size_t taps = 200) {
  DataSet d;
  d.nTaps = taps;
  learning::Rng rng(static_cast<uint64_t>(phase * 1000) + 7);
  for (int n = 0; n < frames; ++n) {
    const double t = 50.0 + 0.1 * n;
    const double y = 0.6 * std::sin(2 * M_PI * t / 9.7 + phase);
    d.time.push_back(t);
    d.obstacleY.push_back(y);
    d.agentY.push_back(0);
    d.agentCd.push_back(1.4);
    d.agentCl.push_back(0);
    d.obstacleCd.push_back(1.3);
    d.obstacleCl.push_back(0);
    for (size_t i = 0; i < taps; ++i) {
      const double a = 2 * M_PI * double(i) / double(taps);
      d.p.push_back(float(std::cos(a - 2 * t) + y * std::cos(2 * a) + 0.05 * rng.normal()));
    }
  }
  d.manifest = {{"synthetic", "travelling wave"}, {"phase", phase}};
  return d;
}

// 40 steps, a checkpoint every 10.
inline json tinyPretrainConfig() {
  return {{"window", 8},
          {"batchSize", 16},
          {"chunks", 2},
          {"steps", 40},
          {"logEvery", 5},
          {"checkpointEvery", 10},
          {"learningRate", 3e-3},
          {"validationFraction", 0.2},
          {"validationWindows", 32}};
}

inline std::string writeJson(const std::string& path, const json& j) {
  writeText(path, j.dump());
  return path;
}

inline PretrainOptions pretrainOptions(const std::string& data, const std::string& out,
                                       const std::string& config, std::ostream& log) {
  PretrainOptions o;
  o.data = data;
  o.out = out;
  o.configPath = config;
  o.plot = false;
  o.progress = &log;
  return o;
}

// The synthetic rl run of these tests: 4 episodes of the reduced preset's 5 actions, window 10.
inline json tinyRlConfig() {
  return {{"episodes", 4}, {"window", 10}, {"developTime", 2}, {"policyLr", 1e-3}};
}

inline RlOptions syntheticRl(const std::string& out, const std::string& config, std::ostream& log) {
  RlOptions o;
  o.out = out;
  o.preset = "reduced";
  o.configPath = config;
  o.environment = "synthetic";
  o.encoders = {"baseline"};
  o.plot = false;
  o.progress = &log;
  return o;
}

// The learning curve of a run folder: mean_cd and actions of every episode, as logged.
inline std::vector<json> curveOf(const std::string& runFolder) {
  std::vector<json> curve;
  for (const json& line : readJsonLines(runFolder + "/log.jsonl"))
    curve.push_back({{"episode", line.at("episode")},
                     {"mean_cd", line.at("mean_cd")},
                     {"actions", line.at("actions")}});
  return curve;
}

}  // namespace faults
}  // namespace perceptfoam
