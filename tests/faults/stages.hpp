// Inputs of the learning stages for the fault tests (on top of tests/driver/stage_inputs.hpp) and
// reading their results.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "driver/core/dataset.hpp"
#include "driver/stages/pretrain.hpp"
#include "driver/stages/rl.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/rng.h"
#include "tests/driver/stage_inputs.hpp"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace faults {

using nlohmann::json;

// The fault runs keep fewer validation windows than the shared tiny config: their data sets are
// 300 frames.
inline json faultPretrainConfig() {
  json config = tinyPretrainConfig();
  config["validationWindows"] = 32;
  return config;
}

inline std::string writeJson(const std::string& path, const json& j) {
  writeText(path, j.dump());
  return path;
}

// The synthetic rl run of these tests: 4 episodes of the reduced preset's 5 actions, window 10.
inline json tinyRlConfig() {
  return {{"episodes", 4}, {"window", 10}, {"developTime", 2}, {"policyLr", 1e-3}};
}

inline RlOptions syntheticRl(const std::string& out, const std::string& config, std::ostream& log) {
  return syntheticRlOptions(out, config, &log);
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
