#include "driver/stages/rl.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include "driver/core/config_schema.hpp"
#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/run_lock.hpp"
#include "driver/core/training_common.hpp"
#include "driver/fluid/case_config.hpp"
#include "driver/fluid/case_writer.hpp"
#include "driver/fluid/openfoam_environment.hpp"
#include "driver/fluid/synthetic_environment.hpp"
#include "learning/ppo.h"
#include "learning/state_dict.h"

namespace perceptfoam {
namespace fs = std::filesystem;
using json = nlohmann::json;
using learning::Mat;

// ---- Action mapping -----------------------------------------------------------------------------

PhysicalAction physicalAction(double x0, double x1, const ActionBounds& b) {
  x0 = std::clamp(x0, -1.0, 1.0), x1 = std::clamp(x1, -1.0, 1.0);
  return {x0, b.velMin + (b.velMax - b.velMin) * 0.5 * (x1 + 1.0)};
}

AgentMove agentMove(const PhysicalAction& a, double y, const ActionBounds& b) {
  // Cross the centreline: the target lies on the other side of y = 0 (from y = 0: +y, a fixed
  // convention, so that the distance out is the policy's whole choice).
  const double side = y > 0 ? -1.0 : 1.0;
  const double distance = b.posMax * 0.5 * (std::clamp(a.aPos, -1.0, 1.0) + 1.0);
  AgentMove move;
  move.yTarget = side * distance;
  const double speed = std::clamp(a.aVel, b.velMin, b.velMax);
  move.duration = std::max(std::abs(move.yTarget - y) / speed, b.minMoveTime);
  return move;
}

// ---- Configuration ------------------------------------------------------------------------------

namespace {

const ConfigSchema<RlConfig>& rlSchema() {
  static const ConfigSchema<RlConfig> schema = [] {
    ConfigSchema<RlConfig> s("config");
    s.choice(
        "mesh", {"small", "medium", "paperCoarse", "paperFine"},
        "mesh preset of the two-cylinder case", [](auto& c) -> auto& { return c.mesh; });
    s.number(
        "Re", {10, 300}, "Reynolds number", [](auto& c) -> auto& { return c.Re; });
    s.integer(
        "episodes", {1, 100000}, "episodes per run", [](auto& c) -> auto& { return c.episodes; });
    s.integer(
        "actionsPerEpisode", {1, 1000}, "actions per episode (paper 10)",
        [](auto& c) -> auto& { return c.actionsPerEpisode; });
    s.integer(
        "window", {2, 10000}, "pressure frames in a state (100 = 10 units)",
        [](auto& c) -> auto& { return c.window; });
    s.number(
        "developTime", {0.1, 1e6},
        "simulated units run once before the first episode (developed flow)",
        [](auto& c) -> auto& { return c.developTime; });
    s.number(
        "posMax", {0.01, 1},
        "largest |y'|: a move goes to |y'| = posMax (a_pos + 1) / 2 across the centreline",
        [](auto& c) -> auto& { return c.bounds.posMax; });
    s.number(
        "velMin", {0.01, 10}, "smallest a_vel (mean speed of a move)",
        [](auto& c) -> auto& { return c.bounds.velMin; });
    s.number(
        "velMax", {0.01, 10}, "largest a_vel", [](auto& c) -> auto& { return c.bounds.velMax; });
    s.number(
        "minMoveTime", {0.1, 1000}, "shortest move duration",
        [](auto& c) -> auto& { return c.bounds.minMoveTime; });
    s.number(
        "stdStart", {1e-4, 10}, "action std at episode 0 (policy units)",
        [](auto& c) -> auto& { return c.stdStart; });
    s.number(
        "stdEnd", {1e-4, 10}, "action std after stdEpisodes episodes",
        [](auto& c) -> auto& { return c.stdEnd; });
    s.integer(
        "stdEpisodes", {1, 100000}, "episodes over which the std falls",
        [](auto& c) -> auto& { return c.stdEpisodes; });
    s.choice(
        "stdSchedule", {"exponential", "linear"}, "shape of the std fall",
        [](auto& c) -> auto& { return c.stdSchedule; });
    s.number(
        "gamma", {0, 1}, "discount per action", [](auto& c) -> auto& { return c.ppo.gamma; });
    s.number(
        "gaeLambda", {0, 1}, "GAE lambda", [](auto& c) -> auto& { return c.ppo.gae_lambda; });
    s.number(
        "clip", {0.01, 1}, "PPO clipping epsilon", [](auto& c) -> auto& { return c.ppo.clip; });
    s.integer(
        "ppoEpochs", {1, 1000}, "passes over each rollout per update",
        [](auto& c) -> auto& { return c.ppo.epochs; });
    s.integer(
        "minibatch", {1, 100000},
        "transitions per gradient step (more than the rollout: the whole rollout)",
        [](auto& c) -> auto& { return c.ppo.minibatch; });
    s.number(
        "policyLr", {0, 1}, "Adam learning rate of the policy network",
        [](auto& c) -> auto& { return c.ppo.policy_lr; });
    s.number(
        "valueLr", {0, 1}, "Adam learning rate of the value network",
        [](auto& c) -> auto& { return c.ppo.value_lr; });
    s.number(
        "maxGradNorm", {0, 1e6}, "global gradient-norm clip (0 = off)",
        [](auto& c) -> auto& { return c.ppo.max_grad_norm; });
    s.number(
        "targetKl", {0, 10},
        "KL early stopping: an update ends after an epoch whose mean approx KL > 1.5 targetKl "
        "(0 = off)",
        [](auto& c) -> auto& { return c.ppo.target_kl; });
    s.boolean(
        "centreRewards",
        "subtract the mean reward of every action so far before GAE (returns near the value "
        "net's scale)",
        [](auto& c) -> auto& { return c.centreRewards; });
    s.boolean(
        "normaliseAdvantages", "normalise advantages per update",
        [](auto& c) -> auto& { return c.ppo.normalise_advantages; });
    s.boolean(
        "trainPerception", "fine-tune the perception layers (false: frozen, only the heads learn)",
        [](auto& c) -> auto& { return c.ppo.train_perception; });
    s.integer(
        "maxRetries", {0, 100}, "redos of an episode whose solver failed, before the run stops",
        [](auto& c) -> auto& { return c.maxRetries; });
    s.intList(
        "snapshotEpisodes", {1, 100000},
        "episodes whose final flow is kept for figures (empty: the first and the last)",
        [](auto& c) -> auto& { return c.snapshotEpisodes; });
    s.seed(
        "seed", "first seed (a run's seed sets initialisation and draws)",
        [](auto& c) -> auto& { return c.seed; });
    s.check([](const RlConfig& c, const ConfigSource& source) {
      if (c.bounds.velMin > c.bounds.velMax)
        source.fail("field 'velMin' = " + formatNumber(c.bounds.velMin) +
                    " must not exceed 'velMax' = " + formatNumber(c.bounds.velMax));
      if (c.developTime * 10 + 1e-9 < c.window)
        source.fail("field 'window' = " + std::to_string(c.window) +
                    " frames needs developTime >= " + formatNumber(c.window / 10.0) +
                    " units of developed flow before the first state (developTime = " +
                    formatNumber(c.developTime) + ")");
    });
    return s;
  }();
  return schema;
}

}  // namespace

json RlConfig::toJson() const { return rlSchema().toJson(*this); }

RlConfig rlPreset(const std::string& name) {
  RlConfig c;
  if (name == "paper") {
    c.mesh = "paperCoarse";
  } else if (name == "paperSmall") {
    // The campaign: the paper's numbers (the defaults) on the small mesh, two cores.
  } else if (name == "reduced") {
    // Two cores: ~15 simulated units per episode on the small mesh (~2 min), 30 episodes a run.
    c.episodes = 30;
    c.actionsPerEpisode = 5;
    c.stdEpisodes = 30;
    c.developTime = 60;
    c.ppo.minibatch = 5;
    // The paper's rates (the defaults). Until the learning-signal fix this preset used 10x and 3x
    // them; with centred rewards on the synthetic wake (5 seeds, last 6 of 30 episodes) the
    // paper's rates end at 0.3705 on average and the higher ones at 0.3742 (docs/rl.md).
  } else if (name == "tiny") {
    // CI: every action is a 1-unit move (|dy| <= 0.4 at >= 0.4 per unit).
    c.episodes = 2;
    c.actionsPerEpisode = 2;
    c.window = 10;
    c.developTime = 2;
    c.bounds.posMax = 0.2;
    c.bounds.velMin = 0.4;
    c.bounds.velMax = 0.5;
    c.stdEpisodes = 2;
    c.ppo.epochs = 2;
    c.ppo.minibatch = 2;
  } else {
    throw ConfigError("rl: unknown --preset '" + name +
                      "' (allowed: reduced, paper, paperSmall, tiny)");
  }
  return c;
}

RlConfig parseRlConfig(const json& j, const std::string& source, RlConfig base) {
  return rlSchema().parse(j, source, std::move(base));
}

std::string rlConfigFieldTable() { return rlSchema().helpText(); }

// ---- The run ------------------------------------------------------------------------------------

namespace {

constexpr const char* kCheckpointFormat = "perceptfoam rl checkpoint v1";

// Pressure frames of the most recent samples, oldest first: the state of the next action.
struct FrameWindow {
  int window = 0;
  std::vector<std::vector<float>> frames;
  void push(const std::vector<double>& p) {
    frames.emplace_back(p.begin(), p.end());
    if (int(frames.size()) > window) frames.erase(frames.begin());
  }
  Mat<float> matrix() const {
    if (int(frames.size()) < window)
      throw std::logic_error("rl: fewer than `window` frames before a state");
    Mat<float> m(Eigen::Index(frames.front().size()), window);
    for (int t = 0; t < window; ++t)
      for (size_t i = 0; i < frames[size_t(t)].size(); ++i)
        m(Eigen::Index(i), t) = frames[size_t(t)][i];
    return m;
  }
};

// What a checkpoint keeps of one environment.
struct EnvState {
  double time = 0, agentY = 0;
  learning::Rng rng;
  FrameWindow frames;
};

json envStateToJson(const EnvState& s) {
  return {{"time", s.time},
          {"agentY", s.agentY},
          {"rng", learning::rng_to_json(s.rng)},
          {"frames", s.frames.frames}};
}
EnvState envStateFromJson(const json& j, int window) {
  EnvState s;
  s.time = j.at("time").get<double>();
  s.agentY = j.at("agentY").get<double>();
  learning::rng_from_json(j.at("rng"), s.rng);
  s.frames.window = window;
  s.frames.frames = j.at("frames").get<std::vector<std::vector<float>>>();
  return s;
}

std::unique_ptr<FluidEnvironment> makeEnvironment(const RlOptions& o, const fs::path& dir) {
  if (o.environment == "synthetic") return std::make_unique<SyntheticEnvironment>(dir);
  SolverRunOptions solver;
  solver.stallTimeout = o.stallTimeout;
  solver.executor = o.executor;
  auto env = std::make_unique<OpenFoamEnvironment>(dir, solver);
  env->setKeptSavedStates(1);
  return env;
}

// The developed-flow state every run starts from, made once in OUT/developed: the case run for
// developTime units with the agent held at y0, ending with a saved state.
struct Developed {
  fs::path dir;
  double time = 0, agentY = 0;
  FrameWindow frames;
};

json developedKey(const RlConfig& c, const std::string& environment) {
  return {{"environment", environment},
          {"mesh", c.mesh},
          {"Re", c.Re},
          {"developTime", c.developTime},
          {"window", c.window}};
}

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
  if (o.environment == "openfoam") {
    fs::remove_all(caseDir);  // an unfinished attempt
    CaseConfig cc;
    cc.preset = c.mesh;
    cc.Re = c.Re;
    cc.endTime = 1e7;        // the driver, not endTime, ends an RL run
    cc.writeInterval = 1e7;  // states are written at episode ends (writeAndStop)
    cc.agent.waitForCommands = true;
    writeCase(cc, caseDir, defaultCaseWriterOptions());
  }
  const std::unique_ptr<FluidEnvironment> env = makeEnvironment(o, caseDir);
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

// A run's environment folder from the developed case: everything but later time folders,
// samples and logs (the restored solver writes its own).
void copyDevelopedCase(const fs::path& from, const fs::path& to, double time) {
  fs::remove_all(to);
  fs::create_directories(to);
  for (const fs::directory_entry& entry : fs::directory_iterator(from)) {
    const std::string name = entry.path().filename().string();
    if (name == "postProcessing" || name.rfind("log.", 0) == 0) continue;
    const std::optional<double> t = parseDouble(name);
    if (t && *t != 0.0 && std::abs(*t - time) > kTimeTolerance) continue;
    fs::copy(entry.path(), to / name, fs::copy_options::recursive);
  }
}

// One episode's record, for log.jsonl and trajectory.jsonl.
struct EpisodeRecord {
  int episode = 0, env = 0;
  double std = 0, tStart = 0, tEnd = 0, wallSeconds = 0, learnerSeconds = 0;
  std::vector<json> actions;
  std::vector<double> rewards;
  double meanCd = 0;
  double meanCdPressure = 0;  // the pressure part, integrated from the taps
  std::vector<double> time, agentY, agentCd;
  int retries = 0;
  double bootstrapValue = 0;  // value of the state after the last action (GAE's V_T)
  double rewardBaseline = 0;  // subtracted from the rewards before GAE (centreRewards)
};

class RlRun {
 public:
  RlRun(const RlConfig& config, const RlOptions& options, const std::string& encoder,
        std::uint64_t seed, const Developed& developed, std::ostream& progress)
      : c_(config),
        o_(options),
        encoder_(encoder),
        seed_(seed),
        developed_(developed),
        progress_(progress) {
    dir_ = fs::path(o_.out) / (encoder_ + "-seed" + std::to_string(seed_));
    const learning::PpoHyperParameters& hp = c_.ppo;
    schedule_.start = c_.stdStart, schedule_.end = c_.stdEnd, schedule_.episodes = c_.stdEpisodes;
    schedule_.exponential = c_.stdSchedule == "exponential";

    // Architecture and input standardisation: from the encoder file when there is one (also for
    // the baseline, so both see the same inputs), else fitted to the developed-flow window.
    learning::PerceptionConfig arch;
    learning::Standardisation<float> standardisation;
    json weights;
    if (!o_.weights.empty()) {
      weights = learning::read_json_file(o_.weights);
      arch = learning::architecture_of(weights, o_.weights);
      learning::PerceptionNet<float> file(arch);
      learning::load_net_json(weights, file, o_.weights);  // checks the file, reads its statistics
      standardisation = file.encoder.standardisation;
    } else {
      standardisation = learning::Standardisation<float>::fit(developed_.frames.matrix());
    }
    agent_ = std::make_unique<learning::PpoAgent>(arch, standardisation,
                                                  encoder_ == "pretrained" ? &weights : nullptr,
                                                  o_.weights, hp, seed_);
    updateRng_.reseed(seed_ * 7919 + 3);
  }

  RlRunResult run() {
    Stopwatch wall;
    const RunLock lock(dir_.string(), o_.commandLine, &progress_);
    const fs::path checkpoint = dir_ / "checkpoint.json";
    const fs::path previous = dir_ / "checkpoint.prev.json";
    std::vector<EnvState> states;
    if (fs::exists(checkpoint) || fs::exists(previous)) {
      if (!o_.resume)
        throw TrainingError(dir_.string() +
                            " already has a checkpoint; pass --resume to "
                            "continue it, or choose another --out");
      states = loadCheckpoint(checkpoint, previous);
    } else {
      removeFolderContents(dir_.string());
      json manifest = makeManifest(c_.toJson(), seed_, o_.commandLine);
      manifest["encoder"] = encoder_;
      manifest["weights"] = o_.weights;
      manifest["environment"] = o_.environment;
      manifest["envs"] = o_.envs;
      manifest["executor"] = toJson(o_.executor);
      manifest["developed"] = {{"dir", developed_.dir.string()}, {"time", developed_.time}};
      writeJsonAtomically((dir_ / "manifest.json").string(), manifest);
      for (int i = 0; i < o_.envs; ++i) {
        EnvState s;
        s.time = developed_.time, s.agentY = developed_.agentY, s.frames = developed_.frames;
        s.rng.reseed(seed_ * 1000003 + std::uint64_t(i) + 1);
        states.push_back(s);
        copyDevelopedCase(developed_.dir / "case", envDir(i), developed_.time);
      }
    }
    envs_.clear();
    for (int i = 0; i < o_.envs && done_ < c_.episodes; ++i) {
      envs_.push_back(makeEnvironment(o_, envDir(i)));
      envs_.back()->restoreState(states[size_t(i)].time);
    }

    const int rounds = (c_.episodes + o_.envs - 1) / o_.envs;
    for (int round = done_ / o_.envs; round < rounds; ++round) {
      const int first = round * o_.envs;
      const int count = std::min(o_.envs, c_.episodes - first);
      const double std = schedule_.at(first);
      std::vector<EpisodeRecord> records(static_cast<size_t>(count));
      std::vector<std::vector<learning::Transition>> trajectories(static_cast<size_t>(count));
      runRound(first, count, std, states, records, trajectories);

      // The update on the merged rollout (the references do not learn).
      Stopwatch learner;
      learning::UpdateStats stats;
      if (learns()) {
        finishTrajectories(records, trajectories);
        std::vector<learning::Transition> rollout;
        for (auto& t : trajectories) rollout.insert(rollout.end(), t.begin(), t.end());
        stats = agent_->update(rollout, std, updateRng_);
      }
      const double updateSeconds = learner.seconds();
      learnerSeconds_ += updateSeconds;
      for (const EpisodeRecord& r : records) learnerSeconds_ += r.learnerSeconds;

      std::vector<json> logLines, trajectoryLines;
      for (EpisodeRecord& r : records) {
        r.learnerSeconds += updateSeconds / double(count);
        logLines.push_back(logLine(r, stats));
        trajectoryLines.push_back({{"episode", r.episode},
                                   {"env", r.env},
                                   {"time", r.time},
                                   {"agent_y", r.agentY},
                                   {"agent_cd", r.agentCd}});
      }
      done_ = first + count;
      for (int i = 0; i < count; ++i)
        if (isSnapshotEpisode(first + i + 1)) saveSnapshot(i, first + i + 1, states[size_t(i)]);
      // Checkpoint first, then the logs: a resume rewrites the logs of the checkpointed round.
      wallAtCheckpoint_ = wallBefore_ + wall.seconds();
      writeCheckpoint(checkpoint, previous, states, logLines, trajectoryLines);
      for (const json& line : logLines) appendJsonLine((dir_ / "log.jsonl").string(), line);
      for (const json& line : trajectoryLines)
        appendJsonLine((dir_ / "trajectory.jsonl").string(), line);
      reportProgress(records, std, wall.seconds());
      if (o_.stopAfterEpisode > 0 && done_ >= o_.stopAfterEpisode && done_ < c_.episodes) {
        progress_ << "rl: stopping after episode " << done_ << " (--stop-after-episode)"
                  << std::endl;
        break;
      }
    }
    for (auto& env : envs_) env->close();
    if (learns()) {
      learning::save_weights((dir_ / "policy.json").string(), agent_->policy());
      learning::save_weights((dir_ / "value.json").string(), agent_->value_net());
    }
    RlRunResult result;
    result.encoder = encoder_, result.seed = seed_;
    // Both over the whole run, earlier invocations (before a resume) included.
    result.wallSeconds = wallBefore_ + wall.seconds();
    result.learnerSeconds = learnerSeconds_;
    for (const json& line : readJsonLines((dir_ / "log.jsonl").string()))
      result.meanCd.push_back(line.at("mean_cd").get<double>());
    return result;
  }

 private:
  fs::path envDir(int i) const { return dir_ / ("env" + std::to_string(i)); }

  // The references (random, stationary) act without a policy and never update.
  bool learns() const { return encoder_ == "pretrained" || encoder_ == "baseline"; }

  bool isSnapshotEpisode(int episode) const {
    if (c_.snapshotEpisodes.empty()) return episode == 1 || episode == c_.episodes;
    return std::find(c_.snapshotEpisodes.begin(), c_.snapshotEpisodes.end(), episode) !=
           c_.snapshotEpisodes.end();
  }

  // Keeps the flow at the end of an episode for the figures (vorticity, surface pressure): a
  // standalone case of the environment's system, constant and saved time folder, and the last
  // window of tap pressures. Taken right after the save, before the next one deletes it.
  void saveSnapshot(int envIndex, int episode, const EnvState& s) {
    const fs::path to = dir_ / "snapshots" /
                        ("episode" + std::to_string(episode) +
                         (o_.envs > 1 ? "-env" + std::to_string(envIndex) : std::string()));
    fs::remove_all(to);
    fs::create_directories(to);
    if (o_.environment == "openfoam") {
      const fs::path from = envDir(envIndex);
      for (const char* name : {"system", "constant", "caseEnvironment", "case.foam"})
        fs::copy(from / name, to / name, fs::copy_options::recursive);
      for (const TimeFolder& folder : timeFolders(from))
        if (std::abs(folder.time - s.time) < kTimeTolerance)
          fs::copy(folder.path, to / folder.path.filename(), fs::copy_options::recursive);
    }
    writeJsonAtomically((to / "taps.json").string(), {{"episode", episode},
                                                      {"env", envIndex},
                                                      {"time", s.time},
                                                      {"agent_y", s.agentY},
                                                      {"sample_interval", 0.1},
                                                      {"frames", s.frames.frames}});
  }

  // One episode of every environment of the round, side by side; an environment whose solver
  // fails is returned to the round's start and its episode redone (up to maxRetries times).
  void runRound(int first, int count, double std, std::vector<EnvState>& states,
                std::vector<EpisodeRecord>& records,
                std::vector<std::vector<learning::Transition>>& trajectories) {
    const std::vector<EnvState> start = states;
    std::vector<std::string> errors(static_cast<size_t>(count));
    std::vector<char> solverFailed(size_t(count), 0);
    auto episode = [&](int i) {
      try {
        runEpisode(i, first + i + 1, std, states[size_t(i)], records[size_t(i)],
                   trajectories[size_t(i)]);
      } catch (const SolverDiverged& error) {
        errors[size_t(i)] = error.what();  // not redone: the same state diverges the same way
      } catch (const SolverError& error) {
        errors[size_t(i)] = error.what();
        solverFailed[size_t(i)] = 1;
      } catch (const std::exception& error) {
        errors[size_t(i)] = error.what();
      }
    };
    if (count == 1) {
      episode(0);
    } else {
      std::vector<std::thread> threads;
      for (int i = 0; i < count; ++i) threads.emplace_back(episode, i);
      for (std::thread& t : threads) t.join();
    }
    for (int i = 0; i < count; ++i) {
      int retries = 0;
      while (!errors[size_t(i)].empty()) {
        if (!solverFailed[size_t(i)] || retries >= c_.maxRetries)
          throw TrainingError("rl: episode " + std::to_string(first + i + 1) + " of " +
                              dir_.string() + " failed" +
                              (retries ? " after " + std::to_string(retries) + " redos" : "") +
                              ": " + errors[size_t(i)]);
        ++retries;
        progress_ << "rl: episode " << first + i + 1 << " env " << i
                  << ": the solver failed; redoing the episode from t = "
                  << formatNumber(start[size_t(i)].time) << " (redo " << retries << "/"
                  << c_.maxRetries << ")\n  " << errors[size_t(i)].substr(0, 300) << std::endl;
        appendJsonLine((dir_ / "events.jsonl").string(), {{"event", "episode_redone"},
                                                          {"episode", first + i + 1},
                                                          {"env", i},
                                                          {"from_time", start[size_t(i)].time},
                                                          {"retry", retries},
                                                          {"error", errors[size_t(i)]}});
        errors[size_t(i)].clear();
        solverFailed[size_t(i)] = 0;
        states[size_t(i)] = start[size_t(i)];
        records[size_t(i)] = {};
        trajectories[size_t(i)].clear();
        try {
          envs_[size_t(i)]->restoreState(start[size_t(i)].time);
        } catch (const SolverError& error) {
          errors[size_t(i)] = error.what();
          solverFailed[size_t(i)] = 1;
          continue;
        }
        episode(i);
      }
      records[size_t(i)].retries = retries;
    }
  }

  void runEpisode(int envIndex, int episode, double std, EnvState& s, EpisodeRecord& r,
                  std::vector<learning::Transition>& trajectory) {
    Stopwatch wall;
    FluidEnvironment& env = *envs_[size_t(envIndex)];
    r.episode = episode, r.env = envIndex, r.std = std, r.tStart = env.time();
    double cdSum = 0, cdPressureSum = 0;
    long cdCount = 0;
    for (int a = 0; a < c_.actionsPerEpisode; ++a) {
      Stopwatch learner;
      learning::Transition t;
      t.window = s.frames.matrix();
      Eigen::VectorXf x(2);
      if (encoder_ == "random") {
        x << float(s.rng.uniform(-1, 1)), float(s.rng.uniform(-1, 1));
      } else if (encoder_ == "stationary") {
        x << -1.0f, 0.0f;  // a_pos = -1: hold the centreline for minMoveTime
      } else {
        const learning::ActionChoice choice = agent_->act(t.window, std, s.rng);
        x = choice.action;
        t.log_prob = choice.log_prob, t.value = choice.value;
      }
      t.action = x;
      r.learnerSeconds += learner.seconds();

      const PhysicalAction action = physicalAction(x(0), x(1), c_.bounds);
      AgentMove move = agentMove(action, env.agentY(), c_.bounds);
      move.saveStateAfter = a + 1 == c_.actionsPerEpisode;
      const double y0 = env.agentY(), t0 = env.time();
      const std::vector<Sample> samples = env.step(move);
      if (samples.empty()) throw SolverError("rl: the solver returned no samples for a move");
      double moveCd = 0, moveCdPressure = 0;
      for (const Sample& sample : samples) {
        s.frames.push(sample.p);
        moveCd += sample.agentCd;
        moveCdPressure += pressureCoefficientsFromTaps(sample.p).cd;
        r.time.push_back(sample.time), r.agentY.push_back(sample.agentY);
        r.agentCd.push_back(sample.agentCd);
      }
      cdSum += moveCd, cdPressureSum += moveCdPressure, cdCount += long(samples.size());
      t.reward = -moveCd / double(samples.size());
      r.rewards.push_back(t.reward);
      r.actions.push_back({{"a_pos", action.aPos},
                           {"a_vel", action.aVel},
                           {"y_from", y0},
                           {"y_target", move.yTarget},
                           {"t_start", t0},
                           {"t_end", env.time()},
                           {"cd_pressure", moveCdPressure / double(samples.size())}});
      t.step = a;
      trajectory.push_back(std::move(t));
    }
    s.time = env.time(), s.agentY = env.agentY();
    r.tEnd = s.time;
    r.meanCd = cdSum / double(std::max(1L, cdCount));
    r.meanCdPressure = cdPressureSum / double(std::max(1L, cdCount));
    if (learns()) {
      Stopwatch learner;
      r.bootstrapValue = agent_->value(s.frames.matrix());
      r.learnerSeconds += learner.seconds();
    }
    r.wallSeconds = wall.seconds();
  }

  // Advantages of the round's trajectories, in episode order (the centring baseline counts the
  // rewards of every episode up to and including the one it is applied to).
  void finishTrajectories(std::vector<EpisodeRecord>& records,
                          std::vector<std::vector<learning::Transition>>& trajectories) {
    for (size_t i = 0; i < trajectories.size(); ++i) {
      for (const learning::Transition& t : trajectories[i]) rewardSum_ += t.reward, ++rewardCount_;
      const double baseline = c_.centreRewards && rewardCount_ ? rewardSum_ / rewardCount_ : 0.0;
      records[i].rewardBaseline = baseline;
      std::vector<learning::Transition>& trajectory = trajectories[i];
      for (learning::Transition& t : trajectory) t.reward -= baseline;
      // The bootstrap value estimates a centred return too: it is the same network's output.
      learning::finish_trajectory(trajectory, records[i].bootstrapValue, c_.ppo.gamma,
                                  c_.ppo.gae_lambda);
    }
  }

  json logLine(const EpisodeRecord& r, const learning::UpdateStats& u) const {
    json line = {{"episode", r.episode},
                 {"env", r.env},
                 {"encoder", encoder_},
                 {"seed", seed_},
                 {"std", r.std},
                 {"actions", r.actions},
                 {"rewards", r.rewards},
                 {"mean_cd", r.meanCd},
                 {"mean_cd_pressure", r.meanCdPressure},
                 {"t_start", r.tStart},
                 {"t_end", r.tEnd},
                 {"wall_s", r.wallSeconds},
                 {"learner_s", r.learnerSeconds},
                 {"retries", r.retries}};
    if (learns()) {
      line["policy_loss"] = u.policy_loss;
      line["value_loss"] = u.value_loss;
      line["approx_kl"] = u.approx_kl;
      line["clip_fraction"] = u.clip_fraction;
      line["gradient_steps"] = u.gradient_steps;
      line["epochs"] = u.epochs;
      line["explained_variance"] = u.explained_variance;
      line["advantage_step_correlation"] = u.advantage_step_correlation;
      line["reward_baseline"] = r.rewardBaseline;
    }
    return line;
  }

  void writeCheckpoint(const fs::path& path, const fs::path& previous,
                       const std::vector<EnvState>& states, const std::vector<json>& logLines,
                       const std::vector<json>& trajectoryLines) {
    json envs = json::array();
    for (const EnvState& s : states) envs.push_back(envStateToJson(s));
    json j = {{"format", kCheckpointFormat},
              {"config", c_.toJson()},
              {"encoder", encoder_},
              {"seed", seed_},
              {"envs_count", o_.envs},
              {"episodes_done", done_},
              {"learner_seconds", learnerSeconds_},
              {"wall_seconds", wallAtCheckpoint_},
              {"envs", envs},
              {"update_rng", learning::rng_to_json(updateRng_)},
              {"reward_sum", rewardSum_},
              {"reward_count", rewardCount_},
              {"last_log", logLines},
              {"last_trajectory", trajectoryLines}};
    if (learns()) j["agent"] = agent_->state_to_json();
    // Rotation: the previous checkpoint stays until the new one is completely on disk.
    writeCheckpointFile(path.string(), previous.string(), j);
  }

  std::vector<EnvState> loadCheckpoint(const fs::path& path, const fs::path& previous) {
    std::string used;
    const json j = loadCheckpointWithFallback(path.string(), previous.string(), kCheckpointFormat,
                                              "rl", progress_, used);
    if (j.at("config") != c_.toJson())
      throw TrainingError(used + " was written with another config: " + j.at("config").dump() +
                          "; resume with the same --preset/--config/--episodes");
    if (j.at("encoder") != encoder_ || j.at("seed").get<std::uint64_t>() != seed_ ||
        j.at("envs_count").get<int>() != o_.envs)
      throw TrainingError(used + " belongs to encoder " + j.at("encoder").dump() + " seed " +
                          j.at("seed").dump() + " with " + j.at("envs_count").dump() +
                          " envs; resume with the same --encoder/--seed/--envs");
    done_ = j.at("episodes_done").get<int>();
    learnerSeconds_ = j.at("learner_seconds").get<double>();
    wallBefore_ = j.value("wall_seconds", 0.0);  // absent in checkpoints of before 2026-12-15
    learning::rng_from_json(j.at("update_rng"), updateRng_);
    rewardSum_ = j.value("reward_sum", 0.0);  // absent before centreRewards existed
    rewardCount_ = j.value("reward_count", 0L);
    if (learns()) agent_->state_from_json(j.at("agent"), used);
    std::vector<EnvState> states;
    for (const json& e : j.at("envs")) states.push_back(envStateFromJson(e, c_.window));
    // Logs: exactly the checkpointed episodes (a kill between checkpoint and log loses nothing,
    // one after an episode beyond it leaves lines that are dropped).
    for (const char* name : {"log.jsonl", "trajectory.jsonl"}) {
      const std::string file = (dir_ / name).string();
      std::vector<json> kept;
      for (const json& line : readJsonLines(file))
        if (line.at("episode").get<int>() <= done_ - int(j.at("last_log").size()))
          kept.push_back(line);
      for (const json& line :
           j.at(std::string(name) == "log.jsonl" ? "last_log" : "last_trajectory"))
        kept.push_back(line);
      std::string text;
      for (const json& line : kept) text += line.dump() + "\n";
      writeFileAtomically(file, text);
    }
    progress_ << "rl: resuming " << dir_.string() << " after episode " << done_
              << " (t = " << formatNumber(states.front().time) << ")" << std::endl;
    return states;
  }

  void reportProgress(const std::vector<EpisodeRecord>& records, double std, double wall) {
    std::ostringstream text;
    text.precision(4);
    text << "rl [" << encoder_ << " seed " << seed_ << "]: episode " << done_ << "/" << c_.episodes
         << " mean Cd";
    for (const EpisodeRecord& r : records) text << " " << r.meanCd;
    text << " std " << std << " t = " << formatNumber(records.back().tEnd) << " wall "
         << formatDuration(wall);
    progress_ << text.str() << std::endl;
  }

  RlConfig c_;
  RlOptions o_;
  std::string encoder_;
  std::uint64_t seed_;
  const Developed& developed_;
  std::ostream& progress_;
  fs::path dir_;
  learning::StdSchedule schedule_;
  std::unique_ptr<learning::PpoAgent> agent_;
  learning::Rng updateRng_;
  std::vector<std::unique_ptr<FluidEnvironment>> envs_;
  int done_ = 0;
  double learnerSeconds_ = 0;
  double wallBefore_ = 0;        // wall seconds of the run before this invocation (resumed)
  double wallAtCheckpoint_ = 0;  // the run's wall seconds when the last checkpoint was written
  double rewardSum_ = 0;         // of every action's raw reward so far (centreRewards)
  long rewardCount_ = 0;
};

}  // namespace

RlResult runRl(const RlOptions& options) {
  std::ostream& progress = options.progress ? *options.progress : std::cerr;
  if (options.out.empty()) throw ConfigError("rl: --out DIR is required");
  if (options.environment != "openfoam" && options.environment != "synthetic")
    throw ConfigError("rl: --environment must be openfoam or synthetic, not '" +
                      options.environment + "'");
  RlConfig config = rlPreset(options.preset);
  if (!options.configPath.empty())
    config = parseRlConfig(readConfigObject(options.configPath), options.configPath, config);
  if (options.episodes > 0) config.episodes = options.episodes;
  if (options.seedGiven) config.seed = options.seed;
  std::vector<std::string> encoders = options.encoders;
  if (encoders.empty()) encoders = {"pretrained"};
  for (const std::string& e : encoders) {
    if (e != "pretrained" && e != "baseline" && e != "random" && e != "stationary")
      throw ConfigError("rl: --encoder must be pretrained, baseline, random or stationary, not '" +
                        e + "'");
    if (e == "pretrained" && options.weights.empty())
      throw ConfigError(
          "rl: --encoder pretrained needs --weights FILE (the encoder.json of "
          "`driver pretrain`)");
  }
  if (!options.weights.empty() && !fs::exists(options.weights))
    throw ConfigError("rl: --weights " + options.weights + ": no such file");
  if (options.envs < 1 || options.repeats < 1)
    throw ConfigError("rl: --envs and --repeats must be at least 1");

  fs::create_directories(options.out);
  const Developed developed = prepareDeveloped(config, options, progress);
  RlResult result;
  for (int k = 0; k < options.repeats; ++k) {
    for (const std::string& encoder : encoders) {
      RlRun run(config, options, encoder, config.seed + std::uint64_t(k), developed, progress);
      result.runs.push_back(run.run());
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
                         {"mean_cd", cd},
                         {"first_episode_cd", cd.front()},
                         {"last_episodes_cd", last},
                         {"all_episodes_cd", all}});
  }
  for (auto& [encoder, e] : byEncoder.items()) {
    std::vector<double> v;
    for (const json& run : e["runs"]) v.push_back(run["last_episodes_cd"].get<double>());
    e["last_episodes_cd_mean"] = meanOf(v);
    e["last_episodes_cd_std"] = spreadOf(v);
    e["last_episodes"] = tail;
  }
  result.summary = {{"config", config.toJson()},
                    {"encoders", byEncoder},
                    {"this_invocation",
                     {{"wall_s", wall},
                      {"learner_s", learner},
                      {"learner_share", wall > 0 ? learner / wall : 0.0},
                      {"envs", options.envs}}}};
  writeJsonAtomically((fs::path(options.out) / "summary.json").string(), result.summary);
  for (auto& [encoder, e] : byEncoder.items())
    progress << "rl: " << encoder << ": mean Cd over the last " << tail << " episodes "
             << e["last_episodes_cd_mean"].get<double>() << " +- "
             << e["last_episodes_cd_std"].get<double>() << " (" << e["runs"].size() << " runs)"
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
