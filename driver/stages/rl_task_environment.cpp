// The task of `driver rl`, one action at a time (rl_task_environment.hpp).
#include "driver/stages/rl_task_environment.hpp"

#include <optional>
#include <ostream>
#include <stdexcept>

#include "driver/core/config_schema.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/numbers.hpp"
#include "driver/fluid/case_config.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

RlOptions rlOptionsOf(const RlTaskEnvironmentConfig& c) {
  RlOptions o;
  o.out = c.out.string();
  o.environment = c.environment;
  o.stallTimeout = c.stallTimeout;
  o.commandLine = {"perceptfoam.make", c.name};
  return o;
}

}  // namespace

RlTaskEnvironmentConfig parseRlTaskEnvironmentConfig(const json& j, const std::string& source) {
  if (!j.is_object()) throw ConfigError(source + ": the configuration must be an object");
  RlTaskEnvironmentConfig c;
  json task = j;
  const auto take = [&](const char* key) -> std::optional<json> {
    if (!task.contains(key)) return std::nullopt;
    json value = task.at(key);
    task.erase(key);
    return value;
  };
  const auto text = [&](const char* key, const json& value) {
    if (!value.is_string()) throw ConfigError(source + ": " + key + ": must be a string");
    return value.get<std::string>();
  };
  if (const auto v = take("environment")) {
    c.environment = text("environment", *v);
    if (c.environment != "openfoam" && c.environment != "synthetic")
      throw ConfigError(source + ": environment: '" + c.environment +
                        "' (allowed: openfoam, synthetic)");
  }
  if (const auto v = take("out")) c.out = text("out", *v);
  if (c.out.empty())
    throw ConfigError(source + ": out: required (the folder the environment works in)");
  if (const auto v = take("name")) {
    c.name = text("name", *v);
    if (c.name.empty() || c.name.find('/') != std::string::npos || c.name == "developed" ||
        c.name == "." || c.name == "..")
      throw ConfigError(source + ": name: '" + c.name +
                        "' (a folder name inside out, not 'developed')");
  }
  if (const auto v = take("stallTimeout")) {
    if (!v->is_number() || v->get<double>() <= 0)
      throw ConfigError(source + ": stallTimeout: must be a number > 0 (wall seconds)");
    c.stallTimeout = v->get<double>();
  }
  std::string preset = "paperSmall";
  if (const auto v = take("preset")) preset = text("preset", *v);
  try {
    c.task = rlPreset(preset);
  } catch (const ConfigError&) {
    throw ConfigError(source + ": preset: '" + preset +
                      "' (allowed: paper, paperSmall, reduced, tiny)");
  }
  c.task = parseRlConfig(task, source, c.task);
  return c;
}

RlTaskEnvironment::RlTaskEnvironment(RlTaskEnvironmentConfig config)
    : config_(std::move(config)), lock_(folder().string(), rlOptionsOf(config_).commandLine) {}

RlTaskEnvironment::~RlTaskEnvironment() { close(); }

int RlTaskEnvironment::taps() { return CaseConfig{}.nTaps; }

namespace {
void refuseClosed(const RlTaskEnvironment& env, const char* call) {
  if (env.closed())
    throw std::logic_error("perceptfoam: " + std::string(call) + " on a closed environment (" +
                           env.folder().string() + "); make a new one to go on");
}
}  // namespace

std::vector<std::vector<float>> RlTaskEnvironment::reset(bool restoreDeveloped,
                                                         std::ostream& progress) {
  refuseClosed(*this, "reset()");
  if (!env_) {
    const RlOptions options = rlOptionsOf(config_);
    developed_ = prepareDeveloped(config_.task, options, progress);
    if (developed_.frames.frames.front().size() != size_t(taps()))
      throw std::logic_error("perceptfoam: the developed flow has " +
                             std::to_string(developed_.frames.frames.front().size()) +
                             " taps a frame, not " + std::to_string(taps()));
    const FlowFactory factory = flowFactory(config_.task, options);
    writeJsonAtomically(
        (folder() / "task.json").string(),
        {{"environment", config_.environment},
         {"developed", {{"dir", developed_.dir.string()}, {"time", developed_.time}}},
         {"config", config_.task.toJson()}});
    factory.fork(developed_.dir / "case", folder() / "flow", developed_.time);
    env_ = factory.make(folder() / "flow");
    restoreDeveloped = true;
  }
  if (restoreDeveloped) {
    env_->restoreState(developed_.time);
    frames_ = developed_.frames;
  }
  actions_ = 0;
  return frames_.frames;
}

RlTaskStep RlTaskEnvironment::step(double x0, double x1) {
  refuseClosed(*this, "step()");
  if (!env_ || actions_ < 0) throw std::logic_error("perceptfoam: step() before reset()");
  if (actions_ >= config_.task.actionsPerEpisode)
    throw std::logic_error("perceptfoam: the episode ended after " +
                           std::to_string(config_.task.actionsPerEpisode) +
                           " actions (truncated); call reset() to start the next one");
  const ActionOutcome o = takeAction(*env_, config_.task, x0, x1, /*saveStateAfter=*/false);
  RlTaskStep s;
  for (const Sample& sample : o.samples) {
    frames_.push(sample.p);
    s.cd += sample.agentCd, s.cl += sample.agentCl;
  }
  s.samples = int(o.samples.size());
  s.cd /= double(s.samples), s.cl /= double(s.samples);
  s.window = frames_.frames;
  s.reward = o.reward.reward;
  s.parts = o.reward;
  s.y = env_->agentY(), s.yTarget = o.move.yTarget, s.time = env_->time();
  s.duration = s.time - o.tBefore;
  s.truncated = ++actions_ == config_.task.actionsPerEpisode;
  return s;
}

void RlTaskEnvironment::close() {
  if (env_) env_->close();
  env_.reset();
  actions_ = -1;
  lock_.release();
  closed_ = true;
}

}  // namespace perceptfoam
