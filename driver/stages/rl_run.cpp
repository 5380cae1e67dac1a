#include "driver/stages/rl_run.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>
#include <thread>

#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/run_files.hpp"
#include "driver/core/run_folder.hpp"
#include "driver/fluid/flow_factory.hpp"
#include "learning/ppo.h"
#include "learning/state_dict.h"

namespace perceptfoam {
namespace fs = std::filesystem;
using json = nlohmann::json;
using learning::Mat;

// The flow every environment of a run lives in.
FlowFactory flowFactory(const RlConfig& c, const RlOptions& o) {
  FlowSpec spec;
  spec.environment = o.environment;
  spec.mesh = c.mesh;
  spec.Re = c.Re;
  spec.obstacleMode = c.obstacleMode;
  spec.obstacleSeed = c.obstacleSeed;
  spec.obstacleUntil = c.obstacleUntil;
  spec.stallTimeout = o.stallTimeout;
  spec.executor = o.executor;
  return FlowFactory(spec);
}

namespace {

constexpr const char* kCheckpointFormat = "perceptfoam rl checkpoint v1";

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

class RlRun {
 public:
  RlRun(const RlConfig& config, const RlOptions& options, const std::string& encoder,
        std::uint64_t seed, const Developed& developed, std::ostream& progress)
      : c_(config),
        o_(options),
        encoder_(encoder),
        seed_(seed),
        factory_(flowFactory(config, options)),
        developed_(developed),
        progress_(progress) {
    dir_ = fs::path(o_.out) /
           (o_.runName.empty() ? encoder_ + "-seed" + std::to_string(seed_) : o_.runName);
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
      auto file = std::make_unique<learning::PerceptionNet<float>>(arch);
      learning::load_net_json(weights, *file, o_.weights);  // checks the file, reads its statistics
      standardisation = file->encoder.standardisation;
      // `driver rl evaluate`: the file is the policy that acts.
      if (encoder_ == "evaluate") evaluated_ = std::move(file);
    } else {
      standardisation = learning::Standardisation<float>::fit(developed_.frames.matrix());
    }
    agent_ = std::make_unique<learning::PpoAgent>(arch, standardisation,
                                                  encoder_ == "pretrained" ? &weights : nullptr,
                                                  o_.weights, c_.ppo, seed_);
    updateRng_.reseed(seed_ * 7919 + 3);
    if (evaluated_) {
      if (!evaluated_->has_head(learning::PpoAgent::kPolicyHead))
        throw ConfigError("rl evaluate: " + o_.weights + " has no '" +
                          learning::PpoAgent::kPolicyHead +
                          "' head: give a run's policy.json (driver rl's trained policy)");
    }
    if (isMovePolicy(encoder_))
      moves_ = makeReferencePolicy(encoder_, c_.reference, factory_.obstaclePosition(),
                                   int(developed_.frames.frames.front().size()));
  }

  RlRunResult run() {
    Stopwatch wall;
    const RunFolder folder(dir_.string(), "rl", kCheckpointFormat, o_.commandLine, &progress_);
    std::vector<EnvState> states;
    if (folder.hasCheckpoint()) {
      if (!o_.resume) folder.refuseCheckpoint();
      states = loadCheckpoint(folder);
    } else {
      removeFolderContents(dir_.string());
      json manifest = makeManifest(c_.toJson(), seed_, o_.commandLine);
      manifest["encoder"] = encoder_;
      manifest["weights"] = o_.weights;
      manifest["environment"] = o_.environment;
      manifest["envs"] = o_.envs;
      manifest["executor"] = toJson(o_.executor);
      manifest["developed"] = {{"dir", developed_.dir.string()}, {"time", developed_.time}};
      folder.writeManifest(manifest);
      for (int i = 0; i < o_.envs; ++i) {
        EnvState s;
        s.time = developed_.time, s.agentY = developed_.agentY, s.frames = developed_.frames;
        s.rng.reseed(seed_ * 1000003 + std::uint64_t(i) + 1);
        states.push_back(s);
        factory_.fork(developed_.forkFrom(), envDir(i), developed_.time);
      }
    }
    envs_.clear();
    for (int i = 0; i < o_.envs && done_ < c_.episodes; ++i) {
      envs_.push_back(factory_.make(envDir(i)));
      envs_.back()->restoreState(states[size_t(i)].time);
    }

    const int rounds = (c_.episodes + o_.envs - 1) / o_.envs;
    for (int round = done_ / o_.envs; round < rounds; ++round) {
      if (reachedStopTime(states)) break;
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
        logLines.push_back(episodeLogLine(r, encoder_, seed_, learns() ? &stats : nullptr));
        trajectoryLines.push_back({{"episode", r.episode},
                                   {"env", r.env},
                                   {"time", r.time},
                                   {"agent_y", r.agentY},
                                   {"agent_cd", r.agentCd},
                                   {"agent_cl", r.agentCl},
                                   {"obstacle_y", r.obstacleY}});
      }
      done_ = first + count;
      for (int i = 0; i < count; ++i)
        if (isSnapshotEpisode(first + i + 1)) saveSnapshot(i, first + i + 1, states[size_t(i)]);
      // Checkpoint first, then the logs: a resume rewrites the logs of the checkpointed round.
      wallAtCheckpoint_ = wallBefore_ + wall.seconds();
      writeCheckpoint(folder, states, logLines, trajectoryLines);
      for (const json& line : logLines) folder.appendLog("log.jsonl", line);
      for (const json& line : trajectoryLines) folder.appendLog("trajectory.jsonl", line);
      reportProgress(records, std, wall.seconds());
      if (o_.stopAfterEpisode > 0 && done_ >= o_.stopAfterEpisode && done_ < c_.episodes &&
          !reachedStopTime(states)) {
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

  // The references (random, stationary, the move policies) act without a policy and never update.
  bool learns() const { return encoder_ == "pretrained" || encoder_ == "baseline"; }

  // Every environment has reached c.stopTime (when it is set).
  bool reachedStopTime(const std::vector<EnvState>& states) const {
    if (!(c_.stopTime > 0) || done_ == 0) return false;
    return std::all_of(states.begin(), states.end(),
                       [&](const EnvState& s) { return s.time >= c_.stopTime - 1e-9; });
  }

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
    factory_.snapshot(envDir(envIndex), to, s.time);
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
    r.episode = episode, r.env = envIndex, r.std = evaluated_ ? 0.0 : std;
    const auto choose = [&](const Mat<float>& window, learning::Rng& rng,
                            learning::Transition& t) -> Eigen::VectorXf {
      Eigen::VectorXf x(2);
      if (encoder_ == "random") {
        x << float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1));
      } else if (encoder_ == "stationary") {
        x << -1.0f, 0.0f;  // a_pos = -1: hold the centreline for minMoveTime
      } else if (evaluated_) {
        x = learning::policy_mean(*evaluated_, window);  // the trained policy's, no noise
      } else {
        const learning::ActionChoice choice = agent_->act(window, std, rng);
        x = choice.action;
        t.log_prob = choice.log_prob, t.value = choice.value;
      }
      return x;
    };
    MoveChooser chooseMove;
    if (moves_) chooseMove = [&](const DecisionState& state) { return moves_->decide(state); };
    playEpisode(env, c_, choose, s, r, trajectory, chooseMove);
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
      std::vector<double> rewards;
      for (const learning::Transition& t : trajectories[i]) rewards.push_back(t.reward);
      for (double r : rewards) rewardSum_ += r, ++rewardCount_;
      recentRewards_.push_back(rewards);
      while (int(recentRewards_.size()) > c_.rewardWindow)
        recentRewards_.erase(recentRewards_.begin());
      double baseline = 0, scale = 1;
      if (c_.centreRewards && c_.rewardBaseline == "window") {
        std::vector<double> recent;
        for (const auto& episode : recentRewards_)
          recent.insert(recent.end(), episode.begin(), episode.end());
        baseline = meanOf(recent);
        const double spread = spreadOf(recent);
        scale = spread > 1e-12 ? spread : 1.0;
      } else if (c_.centreRewards && rewardCount_) {
        baseline = rewardSum_ / double(rewardCount_);
      }
      records[i].rewardBaseline = baseline;
      records[i].rewardScale = scale;
      std::vector<learning::Transition>& trajectory = trajectories[i];
      for (learning::Transition& t : trajectory) t.reward = (t.reward - baseline) / scale;
      // The bootstrap value estimates a centred return too: it is the same network's output.
      learning::finish_trajectory(trajectory, records[i].bootstrapValue, c_.ppo.gamma,
                                  c_.ppo.gae_lambda);
    }
  }

  void writeCheckpoint(const RunFolder& folder, const std::vector<EnvState>& states,
                       const std::vector<json>& logLines,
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
              {"recent_rewards", recentRewards_},
              {"last_log", logLines},
              {"last_trajectory", trajectoryLines}};
    if (learns()) j["agent"] = agent_->state_to_json();
    folder.writeCheckpoint(j);
  }

  std::vector<EnvState> loadCheckpoint(const RunFolder& folder) {
    std::string used;
    const json j = folder.readCheckpoint(progress_, used);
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
    if (j.contains("recent_rewards"))  // absent before rewardBaseline existed
      recentRewards_ = j.at("recent_rewards").get<std::vector<std::vector<double>>>();
    if (learns()) agent_->state_from_json(j.at("agent"), used);
    std::vector<EnvState> states;
    for (const json& e : j.at("envs")) states.push_back(envStateFromJson(e, c_.window));
    // Logs: exactly the checkpointed episodes (a kill between checkpoint and log loses nothing,
    // one after an episode beyond it leaves lines that are dropped).
    const int logged = done_ - int(j.at("last_log").size());
    const auto beforeTheLastRound = [&](const json& line) {
      return line.at("episode").get<int>() <= logged;
    };
    folder.cutLog("log.jsonl", beforeTheLastRound, j.at("last_log").get<std::vector<json>>());
    folder.cutLog("trajectory.jsonl", beforeTheLastRound,
                  j.at("last_trajectory").get<std::vector<json>>());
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
  const FlowFactory factory_;
  const Developed& developed_;
  std::ostream& progress_;
  fs::path dir_;
  learning::StdSchedule schedule_;
  std::unique_ptr<learning::PpoAgent> agent_;
  std::unique_ptr<ReferencePolicy> moves_;  // a reference that chooses its moves (isMovePolicy)
  std::unique_ptr<learning::PerceptionNet<float>> evaluated_;  // encoder "evaluate": the policy
  learning::Rng updateRng_;
  std::vector<std::unique_ptr<FluidEnvironment>> envs_;
  int done_ = 0;
  double learnerSeconds_ = 0;
  double wallBefore_ = 0;        // wall seconds of the run before this invocation (resumed)
  double wallAtCheckpoint_ = 0;  // the run's wall seconds when the last checkpoint was written
  double rewardSum_ = 0;         // of every action's raw reward so far (centreRewards)
  long rewardCount_ = 0;
  std::vector<std::vector<double>> recentRewards_;  // the last rewardWindow episodes' rewards
};

}  // namespace

Developed developedFromRun(const fs::path& run, int window) {
  fs::path file = run / "checkpoint.json";
  if (!fs::exists(file)) file = run / "checkpoint.prev.json";
  if (!fs::exists(file))
    throw ConfigError("rl evaluate: --from " + run.string() +
                      " has no checkpoint.json: give a folder of a driver rl run");
  const json j = readJsonFile(file.string());
  const json& env = j.at("envs").at(0);
  Developed d;
  d.dir = run;
  d.caseDir = run / "env0";
  d.time = env.at("time").get<double>();
  d.agentY = env.at("agentY").get<double>();
  d.frames.window = window;
  d.frames.frames = env.at("frames").get<std::vector<std::vector<float>>>();
  if (int(d.frames.frames.size()) != window)
    throw ConfigError("rl evaluate: " + file.string() + " holds a window of " +
                      std::to_string(d.frames.frames.size()) + " frames, the config's is " +
                      std::to_string(window) + " (give the run's --preset/--config)");
  return d;
}

RlRunResult runOneRl(const RlConfig& config, const RlOptions& options, const std::string& encoder,
                     std::uint64_t seed, const Developed& developed, std::ostream& progress) {
  RlRun run(config, options, encoder, seed, developed, progress);
  return run.run();
}

}  // namespace perceptfoam
