#include "driver/stages/rl.hpp"

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>

#include "driver/core/config_schema.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/run_files.hpp"
#include "driver/core/run_lock.hpp"
#include "driver/stages/rl_run.hpp"
#include "driver/stages/rl_task_environment.hpp"
#include "learning/state_dict.h"

namespace perceptfoam {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

json developedKey(const RlConfig& c, const std::string& environment) {
  json key = {{"environment", environment},
              {"mesh", c.mesh},
              {"Re", c.Re},
              {"developTime", c.developTime},
              {"window", c.window}};
  if (c.obstacleMode != "fixed") {  // the fixed obstacle's key is as before it could move
    key["obstacleMode"] = c.obstacleMode;
    key["obstacleSeed"] = c.obstacleSeed;
    key["obstacleUntil"] = c.obstacleUntil;
  }
  return key;
}

}  // namespace

Developed prepareDeveloped(const RlConfig& c, const RlOptions& o, std::ostream& progress) {
  Developed d;
  d.dir = fs::path(o.out) / "developed";
  const RunLock lock = RunLock::waitFor(d.dir.string(), o.commandLine, 7 * 86400, &progress);
  const fs::path stateFile = d.dir / "developed.json";
  const json key = developedKey(c, o.environment);
  if (fs::exists(stateFile)) {
    const json s = readJsonFile(stateFile.string());
    if (s.at("key") != key)
      throw ConfigError(stateFile.string() + " was made for " + s.at("key").dump() +
                        ", this run needs " + key.dump() + "; use another --out");
    d.time = s.at("time").get<double>();
    d.agentY = s.at("agentY").get<double>();
    d.frames.window = c.window;
    d.frames.frames = s.at("frames").get<std::vector<std::vector<float>>>();
    return d;
  }
  progress << "rl: making the developed-flow state in " << d.dir.string() << " ("
           << formatNumber(c.developTime) << " units)" << std::endl;
  const fs::path caseDir = d.dir / "case";
  const FlowFactory factory = flowFactory(c, o);
  factory.writeDevelopingCase(caseDir);
  const std::unique_ptr<FluidEnvironment> env = factory.make(caseDir);
  env->reset();
  d.frames.window = c.window;
  // In pieces of at most 10 units, to show progress; the last one ends with a saved state.
  Stopwatch wall;
  while (env->time() < c.developTime - 1e-9) {
    const double piece = std::min(10.0, c.developTime - env->time());
    const bool last = env->time() + piece >= c.developTime - 1e-9;
    for (const Sample& s : env->step({0.0, piece, last})) d.frames.push(s.p);
    progress << "rl: developed flow t = " << formatNumber(env->time()) << " / "
             << formatNumber(c.developTime) << " wall " << formatDuration(wall.seconds())
             << std::endl;
  }
  env->close();
  d.time = env->time();
  d.agentY = env->agentY();
  writeJsonAtomically(
      stateFile.string(),
      {{"key", key}, {"time", d.time}, {"agentY", d.agentY}, {"frames", d.frames.frames}});
  return d;
}

RlResult runRl(const RlOptions& given) {
  RlOptions options = given;
  // An evaluation's folder is named after the run whose policy it evaluates.
  if (options.encoders == std::vector<std::string>{"evaluate"} && options.runName.empty() &&
      !options.weights.empty())
    options.runName = "evaluate-" + fs::absolute(options.weights).parent_path().filename().string();
  std::ostream& progress = options.progress ? *options.progress : std::cerr;
  if (options.out.empty()) throw ConfigError("rl: --out DIR is required");
  if (options.environment != "openfoam" && options.environment != "synthetic")
    throw ConfigError("rl: --environment must be openfoam or synthetic, not '" +
                      options.environment + "'");
  RlConfig config = rlPreset(options.preset);
  if (!options.configPath.empty()) config = rlConfigSchema().load(options.configPath, config);
  if (options.episodes > 0) config.episodes = options.episodes;
  if (options.seedGiven) config.seed = options.seed;
  std::vector<std::string> encoders = options.encoders;
  if (encoders.empty()) encoders = {"pretrained"};
  for (const std::string& e : encoders) {
    if (e == "evaluate") {
      if (encoders.size() != 1 || options.weights.empty())
        throw ConfigError("rl: encoder evaluate (driver rl evaluate) takes one --weights POLICY");
      continue;
    }
    if (e != "pretrained" && e != "baseline" && !isReferencePolicy(e)) {
      std::string allowed = "pretrained, baseline";
      for (const std::string& name : referencePolicyNames()) allowed += ", " + name;
      throw ConfigError("rl: --encoder must be one of " + allowed + ", not '" + e + "'");
    }
    // A reference's settings are checked before any flow is made (a perceptionFollower's
    // weights file: that it exists and fits the flow's taps).
    if (isMovePolicy(e))
      makeReferencePolicy(
          e, config.reference, [](double) { return 0.0; }, RlTaskEnvironment::taps());
    if (e == "pretrained" && options.weights.empty())
      throw ConfigError(
          "rl: --encoder pretrained needs --weights FILE (the encoder.json of "
          "`driver pretrain`)");
  }
  if (!options.weights.empty() && !fs::exists(options.weights))
    throw ConfigError("rl: --weights " + options.weights + ": no such file");
  // The weights file is read and checked against the flow's taps now, before any folder or
  // flow is made (a bad file would otherwise be found after the developed flow, ~15 min).
  if (!options.weights.empty()) {
    learning::PerceptionConfig architecture;
    try {
      architecture =
          learning::architecture_of(learning::read_json_file(options.weights), options.weights);
    } catch (const std::exception& error) {
      throw ConfigError("rl: --weights " + std::string(error.what()));
    }
    if (architecture.taps != RlTaskEnvironment::taps())
      throw ConfigError("rl: --weights " + options.weights + " is a model of " +
                        std::to_string(architecture.taps) + " taps, the flow has " +
                        std::to_string(RlTaskEnvironment::taps()));
  }
  if (options.envs < 1 || options.repeats < 1)
    throw ConfigError("rl: --envs and --repeats must be at least 1");
  if (!options.runName.empty()) {
    if (encoders.size() != 1 || options.repeats != 1)
      throw ConfigError("rl: --run-name names one run: give one --encoder and no --repeats");
    if (options.runName == "developed" || options.runName.find('/') != std::string::npos ||
        options.runName.front() == '.')
      throw ConfigError("rl: --run-name '" + options.runName +
                        "' must be a plain folder name other than 'developed'");
  }

  if (!options.fromRun.empty() && encoders != std::vector<std::string>{"evaluate"})
    throw ConfigError("rl: --from RUN is for driver rl evaluate");
  fs::create_directories(options.out);
  const Developed developed = options.fromRun.empty()
                                  ? prepareDeveloped(config, options, progress)
                                  : developedFromRun(options.fromRun, config.window);
  RlResult result;
  for (int k = 0; k < options.repeats; ++k) {
    for (const std::string& encoder : encoders) {
      result.runs.push_back(
          runOneRl(config, options, encoder, config.seed + std::uint64_t(k), developed, progress));
    }
  }

  // Summary over every run folder in OUT (also those of earlier invocations), under OUT's lock:
  // invocations of other encoders or seeds on the same OUT write it too.
  const RunLock summaryLock = RunLock::waitFor(options.out, options.commandLine, 3600, &progress);
  const int tail = std::max(1, config.episodes / 5);
  json byEncoder = json::object();
  double wall = 0, learner = 0;
  for (const RlRunResult& r : result.runs) wall += r.wallSeconds, learner += r.learnerSeconds;
  for (const fs::directory_entry& entry : fs::directory_iterator(options.out)) {
    const fs::path log = entry.path() / "log.jsonl";
    if (!fs::exists(log)) continue;
    const std::vector<json> lines = readJsonLines(log.string());
    if (lines.empty()) continue;
    const std::string encoder = lines.front().at("encoder").get<std::string>();
    std::vector<double> cd;
    for (const json& l : lines) cd.push_back(l.at("mean_cd").get<double>());
    const size_t n = std::min(size_t(tail), cd.size());
    const double last = meanOf(std::vector<double>(cd.end() - std::ptrdiff_t(n), cd.end()));
    const double all = meanOf(cd);
    json& e = byEncoder[encoder];
    e["runs"].push_back({{"dir", entry.path().filename().string()},
                         {"seed", lines.front().at("seed")},
                         {"episodes", cd.size()},
                         {"meanCd", cd},
                         {"firstEpisodeCd", cd.front()},
                         {"lastEpisodesCd", last},
                         {"allEpisodesCd", all}});
  }
  for (auto& [encoder, e] : byEncoder.items()) {
    std::vector<double> v;
    for (const json& run : e["runs"]) v.push_back(run["lastEpisodesCd"].get<double>());
    e["lastEpisodesCdMean"] = meanOf(v);
    e["lastEpisodesCdStd"] = spreadOf(v);
    e["lastEpisodes"] = tail;
  }
  result.summary = {{"config", config.toJson()},
                    {"encoders", byEncoder},
                    {"thisInvocation",
                     {{"wallSeconds", wall},
                      {"learnerSeconds", learner},
                      {"learnerShare", wall > 0 ? learner / wall : 0.0},
                      {"envs", options.envs}}}};
  writeJsonAtomically((fs::path(options.out) / "summary.json").string(), result.summary);
  for (auto& [encoder, e] : byEncoder.items())
    progress << "rl: " << encoder << ": mean Cd over the last " << tail << " episodes "
             << e["lastEpisodesCdMean"].get<double>() << " +- "
             << e["lastEpisodesCdStd"].get<double>() << " (" << e["runs"].size() << " runs)"
             << std::endl;
  progress << "rl: learner share of the wall time " << (wall > 0 ? 100 * learner / wall : 0) << "%"
           << std::endl;
  if (options.plot) {
    const std::string failure = runPlotScript("plot_rl.py", {options.out});
    if (!failure.empty()) progress << "rl: no figures: " << failure << std::endl;
  }
  return result;
}

}  // namespace perceptfoam
