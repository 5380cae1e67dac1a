// `driver perceive`'s configuration: the field table from which parsing, toJson, --help-config
// and docs/config.md come, and the --pretrained NAME=FILE list.
#include <string>
#include <vector>

#include "driver/core/config_schema.hpp"
#include "driver/stages/perceive.hpp"
#include "driver/stages/training_data.hpp"

namespace perceptfoam {
using nlohmann::json;

const ConfigSchema<PerceiveConfig>& perceiveConfigSchema() {
  static const ConfigSchema<PerceiveConfig> schema = [] {
    ConfigSchema<PerceiveConfig> s("config");
    s.integer(
        "window", {1, 100000}, "frames per input window w (100 = 10 time units)",
        [](auto& c) -> auto& { return c.window; });
    s.integer(
        "labelLag", {0, 100000},
        "the target is taken this many frames before the window's last frame (100 = 10 units)",
        [](auto& c) -> auto& { return c.labelLag; });
    s.choice(
        "target", {"obstacle_y", "obstacle_velocity", "obstacle_cl", "agent_cd_forecast"},
        "what the head estimates at the label frame: the obstacle's y (D, the paper), its "
        "velocity dy/dt (D per time unit), its lift coefficient (the phase of its shedding), or "
        "the agent's mean Cd over the time unit after it (a forecast: with labelLag 0, of the "
        "unit after the window)",
        [](auto& c) -> auto& { return c.target; });
    s.boolean(
        "standardiseLabels",
        "train on labels standardised with the training labels' mean and std (errors are "
        "reported in the target's own units either way)",
        [](auto& c) -> auto& { return c.standardiseLabels; });
    s.number(
        "labelUnits", {0, 1e9},
        "label budget: only the first labelUnits time units of the training set are labelled "
        "(0 = all of it)",
        [](auto& c) -> auto& { return c.labelUnits; });
    s.number(
        "validationFraction", {0, 0.9},
        "last fraction (in time) of the labelled span held out to select the reported step "
        "(0 = none: the minimum test MSE over training, as the paper)",
        [](auto& c) -> auto& { return c.validationFraction; });
    s.intList(
        "head", {1, 4096}, "output sizes of the Linear layers on h, the last must be 1",
        [](auto& c) -> auto& { return c.head; });
    s.choice(
        "headActivation", {"relu", "tanh"}, "activation between head layers",
        [](auto& c) -> auto& { return c.headActivation; });
    s.integer(
        "batchSize", {1, 65536}, "windows per optimiser step (a multiple of chunks)",
        [](auto& c) -> auto& { return c.batchSize; });
    s.integer(
        "chunks", {1, 65536}, "runs of neighbouring windows per batch",
        [](auto& c) -> auto& { return c.chunks; });
    s.integer(
        "steps", {1, 100000000}, "optimiser steps of each agent",
        [](auto& c) -> auto& { return c.steps; });
    s.number(
        "learningRate", {0, 1, true, false},
        "Adam learning rate (of the head, and of all with "
        "encoderLearningRate 0)",
        [](auto& c) -> auto& { return c.learningRate; });
    s.number(
        "encoderLearningRate", {0, 1},
        "Adam learning rate of encoder + GRU when they are trained (0 = learningRate)",
        [](auto& c) -> auto& { return c.encoderLearningRate; });
    s.number(
        "weightDecay", {0, 1}, "Adam L2 weight decay",
        [](auto& c) -> auto& { return c.weightDecay; });
    s.number(
        "gradClip", {0, 1e6}, "global gradient-norm clip (0 = off)",
        [](auto& c) -> auto& { return c.gradClip; });
    s.boolean(
        "trainEncoder", "train encoder + GRU with the head (false: only the head, a linear probe)",
        [](auto& c) -> auto& { return c.trainEncoder; });
    s.integer(
        "evalEvery", {1, 100000000}, "steps between evaluations on all test sets",
        [](auto& c) -> auto& { return c.evalEvery; });
    s.integer(
        "evalStride", {1, 100000},
        "frames between scored test (and validation) windows (1 = every window)",
        [](auto& c) -> auto& { return c.evalStride; });
    s.integer(
        "trainEvalWindows", {1, 10000000},
        "evenly spaced training windows scored for the train MSE",
        [](auto& c) -> auto& { return c.trainEvalWindows; });
    s.integer(
        "checkpointEvery", {1, 100000000},
        "steps between checkpoints (taken at the first evaluation this many steps after the "
        "last, and at the end of each seed): what a killed run loses before --resume",
        [](auto& c) -> auto& { return c.checkpointEvery; });
    s.integer(
        "seeds", {1, 1000}, "seeds per agent (seed, seed + 1, ...)",
        [](auto& c) -> auto& { return c.seeds; });
    s.seed(
        "seed", "first seed: head and baseline initialisation, data order",
        [](auto& c) -> auto& { return c.seed; });
    s.integer(
        "threads", {1, 256}, "threads of the learning module",
        [](auto& c) -> auto& { return c.threads; });
    s.check([](const PerceiveConfig& c, const ConfigSource& source) {
      if (c.head.back() != 1)
        source.fail("field 'head' = " + json(c.head).dump() + " must end with 1 (the target)");
      config_value::requireMultiple(source, "batchSize", c.batchSize, "chunks", c.chunks);
    });
    return s;
  }();
  return schema;
}

std::vector<PretrainedAgent> parsePretrainedAgents(const std::vector<std::string>& values) {
  std::vector<PretrainedAgent> agents;
  for (const std::string& v : values) {
    const size_t eq = v.find('=');
    PretrainedAgent a{eq == std::string::npos ? "pretrained" : v.substr(0, eq),
                      eq == std::string::npos ? v : v.substr(eq + 1)};
    if (a.name.empty() || a.weights.empty())
      throw TrainingError("perceive: --pretrained '" + v + "' must be FILE or NAME=FILE");
    if (a.name == "baseline")
      throw TrainingError("perceive: --pretrained '" + v +
                          "': 'baseline' is the name of the randomly initialised agent");
    for (const PretrainedAgent& other : agents)
      if (other.name == a.name)
        throw TrainingError("perceive: two --pretrained agents are named '" + a.name +
                            "' (use NAME=FILE)");
    agents.push_back(a);
  }
  return agents;
}

json PerceiveConfig::toJson() const { return perceiveConfigSchema().toJson(*this); }

PerceiveConfig parsePerceiveConfig(const json& j, const std::string& source) {
  return perceiveConfigSchema().parse(j, source);
}

PerceiveConfig loadPerceiveConfig(const std::string& path) {
  return perceiveConfigSchema().load(path);
}

}  // namespace perceptfoam
