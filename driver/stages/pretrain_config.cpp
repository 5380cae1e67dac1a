// `driver pretrain`'s configuration: the field table from which parsing, toJson, --help-config
// and docs/config.md come.
#include <string>

#include "driver/core/config_schema.hpp"
#include "driver/stages/pretrain.hpp"

namespace perceptfoam {
using nlohmann::json;

const ConfigSchema<PretrainConfig>& pretrainConfigSchema() {
  static const ConfigSchema<PretrainConfig> schema = [] {
    ConfigSchema<PretrainConfig> s("config");
    s.integer(
        "window", {1, 100000}, "frames per window w (100 = 10 time units at 10 Hz)",
        [](auto& c) -> auto& { return c.window; });
    s.integer(
        "horizon", {1, 10000},
        "frames h between the targets: z_{t+h}, z_{t+2h} are predicted from h_t (paper: 1, the "
        "next two samples; larger h makes the prediction harder)",
        [](auto& c) -> auto& { return c.horizon; });
    s.integer(
        "batchSize", {1, 65536}, "windows per optimiser step (a multiple of chunks)",
        [](auto& c) -> auto& { return c.batchSize; });
    s.integer(
        "chunks", {1, 65536},
        "runs of neighbouring windows per batch (frames shared inside a run; more runs = less "
        "correlated batches)",
        [](auto& c) -> auto& { return c.chunks; });
    s.integer(
        "steps", {1, 100000000}, "optimiser steps", [](auto& c) -> auto& { return c.steps; });
    s.number(
        "learningRate", {0, 1, true, false}, "Adam learning rate (peak, with a schedule)",
        [](auto& c) -> auto& { return c.learningRate; });
    s.choice(
        "lrSchedule", {"constant", "cosine"}, "constant, or cosine decay to 0 at the last step",
        [](auto& c) -> auto& { return c.lrSchedule; });
    s.integer(
        "warmupSteps", {0, 100000000}, "linear warm-up steps (< steps)",
        [](auto& c) -> auto& { return c.warmupSteps; });
    s.number(
        "weightDecay", {0, 1}, "Adam L2 weight decay",
        [](auto& c) -> auto& { return c.weightDecay; });
    s.number(
        "gradClip", {0, 1e6}, "global gradient-norm clip (0 = off)",
        [](auto& c) -> auto& { return c.gradClip; });
    s.choice(
        "target", {"stop_gradient", "ema", "full_gradient"},
        "targets z_{t+1}, z_{t+2}: stop-gradient (SimSiam), EMA encoder (BYOL/SPR), or full "
        "gradient",
        [](auto& c) -> auto& { return c.target; });
    s.number(
        "emaDecay", {0, 1, false, true}, "EMA target: decay per step",
        [](auto& c) -> auto& { return c.emaDecay; });
    s.number(
        "validationFraction", {0, 0.9},
        "last fraction of the series (in time) held out for validation (0 = none)",
        [](auto& c) -> auto& { return c.validationFraction; });
    s.integer(
        "validationWindows", {1, 10000000},
        "at most this many evenly spaced validation windows are scored",
        [](auto& c) -> auto& { return c.validationWindows; });
    s.integer(
        "logEvery", {1, 100000000}, "steps per loss.jsonl line (and validation)",
        [](auto& c) -> auto& { return c.logEvery; });
    s.integer(
        "checkpointEvery", {1, 100000000}, "steps per checkpoint (a multiple of logEvery)",
        [](auto& c) -> auto& { return c.checkpointEvery; });
    s.seed(
        "seed", "initialisation and data order", [](auto& c) -> auto& { return c.seed; });
    s.boolean(
        "perTapStandardisation",
        "standardise each tap on its own (default: one mean/std over all taps, keeps the shape "
        "round the cylinder)",
        [](auto& c) -> auto& { return c.perTapStandardisation; });
    s.integer(
        "threads", {1, 256}, "threads of the learning module (results do not depend on it)",
        [](auto& c) -> auto& { return c.threads; });
    s.check([](const PretrainConfig& c, const ConfigSource& source) {
      config_value::requireMultiple(source, "batchSize", c.batchSize, "chunks", c.chunks);
      config_value::requireMultiple(source, "checkpointEvery", c.checkpointEvery, "logEvery",
                                    c.logEvery);
      if (c.warmupSteps >= c.steps && c.warmupSteps > 0)
        source.fail("field 'warmupSteps' = " + std::to_string(c.warmupSteps) +
                    " must be less than 'steps' = " + std::to_string(c.steps));
    });
    return s;
  }();
  return schema;
}

json PretrainConfig::toJson() const { return pretrainConfigSchema().toJson(*this); }

PretrainConfig parsePretrainConfig(const json& j, const std::string& source) {
  return pretrainConfigSchema().parse(j, source);
}

PretrainConfig loadPretrainConfig(const std::string& path) {
  return pretrainConfigSchema().load(path);
}

}  // namespace perceptfoam
