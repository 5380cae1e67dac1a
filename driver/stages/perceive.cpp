#include "driver/stages/perceive.hpp"

#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>

#include "driver/core/config_schema.hpp"
#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/adam.h"
#include "learning/losses.h"
#include "learning/state_dict.h"
#include "learning/threads.h"

namespace perceptfoam {
namespace fs = std::filesystem;
using learning::Mat;
using nlohmann::json;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kEvaluationBatch = 256;
const char* kHead = "perception";

}  // namespace

const ConfigSchema<PerceiveConfig>& perceiveConfigSchema() {
  static const ConfigSchema<PerceiveConfig> schema = [] {
    ConfigSchema<PerceiveConfig> s("config");
    s.integer(
        "window", {1, 100000}, "frames per input window w (100 = 10 time units)",
        [](auto& c) -> auto& { return c.window; });
    s.integer(
        "labelLag", {0, 100000},
        "target: obstacle y this many frames before the window's last frame (100 = 10 units)",
        [](auto& c) -> auto& { return c.labelLag; });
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
        "learningRate", {0, 1, true, false}, "Adam learning rate",
        [](auto& c) -> auto& { return c.learningRate; });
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
        "evalStride", {1, 100000}, "frames between scored test windows (1 = every window)",
        [](auto& c) -> auto& { return c.evalStride; });
    s.integer(
        "trainEvalWindows", {1, 10000000},
        "evenly spaced training windows scored for the train MSE",
        [](auto& c) -> auto& { return c.trainEvalWindows; });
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
        source.fail("field 'head' = " + json(c.head).dump() +
                    " must end with 1 (the obstacle's y)");
      config_value::requireMultiple(source, "batchSize", c.batchSize, "chunks", c.chunks);
    });
    return s;
  }();
  return schema;
}

namespace {

struct Scores {
  std::vector<double> mse;                      // per test set
  std::vector<std::vector<double>> prediction;  // per test set, per scored window
  double mean = 0;
};

// Windows of one labelled series: starts, labels (1, n) and the label times.
struct Labelled {
  const Series* series = nullptr;
  std::vector<int> starts;
  Mat<float> labels;
  std::vector<double> times;
};

Labelled labelled(const Series& s, const std::vector<int>& starts, int window, int lag) {
  Labelled l;
  l.series = &s;
  l.starts = starts;
  l.labels.resize(1, Eigen::Index(starts.size()));
  for (size_t i = 0; i < starts.size(); ++i) {
    const int frame = starts[i] + window - 1 - lag;
    l.labels(0, Eigen::Index(i)) = float(s.obstacleY[size_t(frame)]);
    l.times.push_back(s.time[size_t(frame)]);
  }
  return l;
}

double score(const learning::PerceptionNet<float>& net, const Labelled& data, int window,
             std::vector<double>* prediction) {
  double sum = 0;
  for (size_t i = 0; i < data.starts.size(); i += kEvaluationBatch) {
    const size_t n = std::min<size_t>(kEvaluationBatch, data.starts.size() - i);
    const std::vector<int> part(data.starts.begin() + long(i), data.starts.begin() + long(i + n));
    const auto batch = learning::make_window_batch(data.series->p, part, window);
    const Mat<float> y = net.head_infer(kHead, net.hidden_infer(batch));
    for (size_t b = 0; b < n; ++b) {
      const double e = double(y(0, Eigen::Index(b))) - double(data.labels(0, Eigen::Index(i + b)));
      sum += e * e;
      if (prediction) prediction->push_back(double(y(0, Eigen::Index(b))));
    }
  }
  return sum / double(data.starts.size());
}

struct Agent {
  std::string name;
  std::unique_ptr<learning::PerceptionNet<float>> net;
  std::unique_ptr<learning::Adam<float>> adam;
  double lossSum = 0;
  int lossN = 0;
  double best = kInf, bestRmse = 0, trainMseAtBest = 0, lastTrainMse = 0, lastTestMse = 0;
  int bestStep = 0;
  json bestPredictions;
};

}  // namespace

json PerceiveConfig::toJson() const { return perceiveConfigSchema().toJson(*this); }

PerceiveConfig parsePerceiveConfig(const json& j, const std::string& source) {
  return perceiveConfigSchema().parse(j, source);
}

PerceiveConfig loadPerceiveConfig(const std::string& path) {
  return perceiveConfigSchema().load(path);
}

PerceiveResult runPerceive(const PerceiveOptions& options) {
  std::ostream& progress = options.progress ? *options.progress : std::cerr;
  const Stopwatch wall;
  if (options.out.empty()) throw TrainingError("perceive: --out RUN is required");
  if (options.tests.empty())
    throw TrainingError("perceive: at least one --test data set is required");
  PerceiveConfig config = options.configPath.empty()
                              ? parsePerceiveConfig(json::object(), "<defaults>")
                              : loadPerceiveConfig(options.configPath);
  if (options.seeds > 0) config.seeds = options.seeds;
  learning::set_num_threads(config.threads);
  if (!options.pretrained.empty() && !fs::exists(options.pretrained))
    throw TrainingError(options.pretrained + ": pretrained weights file not found");

  // ---- Data: every window whose label lies inside its set ----
  const int w = config.window, lag = config.labelLag;
  const int firstStart = std::max(0, lag - w + 1);
  const auto checkSet = [&](const Series& s) {
    const int needed = std::max(w, lag + 1);
    if (s.frames() < needed)
      throw TrainingError(s.path + ": has " + std::to_string(s.frames()) +
                          " samples; a window of " + std::to_string(w) + " frames with its label " +
                          std::to_string(lag) + " frames before the window's end needs at least " +
                          std::to_string(needed));
    for (double y : s.obstacleY)
      if (!std::isfinite(y))
        throw TrainingError(s.path +
                            ": obstacle_y has non-finite values (no obstacle in this data set?)");
  };
  const Series train = loadSeries(options.train, 0);  // the networks take its tap count
  checkSet(train);
  std::vector<Series> tests;
  for (const std::string& path : options.tests) {
    tests.push_back(loadSeries(path, int(train.p.rows())));
    checkSet(tests.back());
    if (std::abs(tests.back().sampleInterval - train.sampleInterval) > 1e-6 * train.sampleInterval)
      throw TrainingError(path + ": sample interval " + formatNumber(tests.back().sampleInterval) +
                          " differs from the training set's " + formatNumber(train.sampleInterval));
  }
  std::vector<Labelled> testData;
  for (const Series& s : tests) {
    std::vector<int> starts;
    for (int st = firstStart; st + w <= s.frames(); st += config.evalStride) starts.push_back(st);
    testData.push_back(labelled(s, starts, w, lag));
  }
  const int lastStart = train.frames() - w;
  const Labelled trainEval =
      labelled(train, evenlySpaced(firstStart, lastStart, config.trainEvalWindows), w, lag);
  Mat<float> allLabels(1,
                       train.frames());  // label of the window starting at s: index s + w - 1 - lag
  for (int i = 0; i < train.frames(); ++i) allLabels(0, i) = float(train.obstacleY[size_t(i)]);

  // ---- Output folder and manifest ----
  fs::create_directories(options.out);
  const auto file = [&](const std::string& name) {
    return (fs::path(options.out) / name).string();
  };
  const std::string logPath = file("log.jsonl");
  fs::remove(logPath);
  json manifest = makeManifest(config.toJson(), config.seed, options.commandLine);
  manifest["stage"] = "perceive";
  manifest["pretrained"] = options.pretrained.empty() ? json(nullptr) : json(options.pretrained);
  manifest["train"] = {
      {"path", train.path}, {"samples", train.frames()}, {"manifest", train.manifest}};
  for (const Series& s : tests)
    manifest["tests"].push_back({{"path", s.path},
                                 {"name", s.name},
                                 {"samples", s.frames()},
                                 {"scoredWindows", testData[&s - tests.data()].starts.size()},
                                 {"manifest", s.manifest}});
  writeJsonAtomically(file("manifest.json"), manifest);

  learning::PerceptionConfig netConfig;
  netConfig.taps = int(train.p.rows());
  netConfig.heads = {{kHead, config.head, learning::activation_from_string(config.headActivation)}};
  std::vector<std::string> agentNames;
  if (!options.pretrained.empty()) agentNames.push_back("pretrained");
  agentNames.push_back("baseline");

  progress << "perceive: " << train.path << ": " << (lastStart - firstStart + 1)
           << " training windows; " << testData.size() << " test sets ("
           << testData[0].starts.size() << " windows in " << tests[0].name << "); " << config.seeds
           << " seeds x " << agentNames.size() << " agents x " << config.steps << " steps, window "
           << w << ", label lag " << lag << "\n";

  PerceiveResult result;
  json summary = {{"agents", json::object()}, {"tests", json::array()}};
  for (const Series& s : tests) summary["tests"].push_back(s.name);
  json predictions = {{"tests", json::object()}, {"agents", json::object()}};
  for (size_t t = 0; t < tests.size(); ++t)
    predictions["tests"][tests[t].name] = {{"time", tests[t].time},
                                           {"obstacle_y", tests[t].obstacleY},
                                           {"label_time", testData[t].times}};

  const long long totalSteps = (long long)config.seeds * config.steps;
  const Stopwatch loopClock;
  double evalSeconds = 0;
  for (int k = 0; k < config.seeds; ++k) {
    const std::uint64_t seed = config.seed + std::uint64_t(k);
    std::vector<Agent> agents;
    for (const std::string& name : agentNames) {
      Agent a;
      a.name = name;
      a.net = std::make_unique<learning::PerceptionNet<float>>(netConfig, seed);
      agents.push_back(std::move(a));
    }
    if (!options.pretrained.empty()) {
      learning::load_weights(options.pretrained, *agents[0].net,
                             learning::LoadOptions{{"encoder", "gru"}});
      agents[1].net->encoder.standardisation = agents[0].net->encoder.standardisation;
    } else {
      agents[0].net->encoder.standardisation = learning::Standardisation<float>::fit(train.p);
    }
    for (Agent& a : agents) {
      const auto params = config.trainEncoder ? a.net->parameters() : a.net->head_parameters(kHead);
      a.adam = std::make_unique<learning::Adam<float>>(std::vector<learning::ParamGroup<float>>{
          {params, config.learningRate, config.weightDecay}});
    }
    learning::Rng rng(seed ^ 0xD1B54A32D192ED03ULL);
    BatchSchedule schedule(firstStart, lastStart, config.batchSize / config.chunks, config.chunks);

    const auto evaluateAll = [&](int step) {
      const Stopwatch evalClock;
      for (Agent& a : agents) {
        json line = {
            {"step", step}, {"agent", a.name}, {"seed", seed}, {"epoch", schedule.epoch()}};
        line["train_loss"] = a.lossN ? json(a.lossSum / a.lossN) : json(nullptr);
        a.lossSum = 0, a.lossN = 0;
        a.lastTrainMse = score(*a.net, trainEval, w, nullptr);
        line["train_mse"] = a.lastTrainMse;
        line["train_rmse"] = std::sqrt(a.lastTrainMse);
        json mse = json::object(), rmse = json::object(), pred = json::object();
        double mean = 0;
        for (size_t t = 0; t < testData.size(); ++t) {
          std::vector<double> p;
          const double e = score(*a.net, testData[t], w, &p);
          mse[tests[t].name] = e;
          rmse[tests[t].name] = std::sqrt(e);
          pred[tests[t].name] = p;
          mean += e / double(testData.size());
        }
        line["test_mse"] = mse;
        line["test_rmse"] = rmse;
        line["test_mse_mean"] = mean;
        line["test_rmse_mean"] = std::sqrt(mean);
        a.lastTestMse = mean;
        if (mean < a.best) {
          a.best = mean, a.bestStep = step, a.bestRmse = std::sqrt(mean),
          a.trainMseAtBest = a.lastTrainMse;
          a.bestPredictions = {
              {"seed", seed}, {"step", step}, {"test_mse", mse}, {"prediction", pred}};
        }
        appendJsonLine(logPath, line);
      }
      evalSeconds += evalClock.seconds();
    };

    evaluateAll(0);
    for (int step = 1; step <= config.steps; ++step) {
      const std::vector<int> starts = schedule.next(rng);
      const auto batch = learning::make_window_batch(train.p, starts, w);
      Mat<float> labels(1, Eigen::Index(starts.size()));
      for (size_t b = 0; b < starts.size(); ++b)
        labels(0, Eigen::Index(b)) = allLabels(0, starts[b] + w - 1 - lag);
      for (Agent& a : agents) {
        a.adam->zero_grad();
        const Mat<float> h =
            config.trainEncoder ? a.net->hidden(batch) : a.net->hidden_infer(batch);
        Mat<float> dy;
        const float loss = learning::mse(a.net->head(kHead, h), labels, &dy);
        if (!std::isfinite(loss))
          throw TrainingError("perceive: the " + a.name + " agent's loss is not finite at step " +
                              std::to_string(step) + " (lower learningRate?)");
        const Mat<float> dh = a.net->head_backward(kHead, dy);
        if (config.trainEncoder) a.net->hidden_backward(dh);
        learning::clip_grad_norm(a.adam->parameters(),
                                 config.gradClip > 0 ? config.gradClip : kInf);
        a.adam->step();
        a.lossSum += loss, ++a.lossN;
      }
      if (step % config.evalEvery == 0 || step == config.steps) {
        evaluateAll(step);
        const double elapsed = loopClock.seconds();
        const long long done = (long long)k * config.steps + step;
        const double rate = double(done) / std::max(elapsed, 1e-9);
        std::ostringstream text;
        text.precision(4);
        text << "perceive: seed " << seed << " step " << step << "/" << config.steps << " epoch "
             << schedule.epoch();
        for (const Agent& a : agents)
          text << " | " << a.name << " train " << a.lastTrainMse << " test " << a.lastTestMse
               << " (best " << a.best << ")";
        text << " | " << rate << " steps/s, ETA "
             << formatDuration(double(totalSteps - done) / rate) << "\n";
        progress << text.str() << std::flush;
      }
    }
    for (Agent& a : agents) {
      learning::save_weights(file(a.name + "_seed" + std::to_string(seed) + ".json"), *a.net);
      PerceiveAgentResult& r = result.agents[a.name];
      r.minTestMse.push_back(a.best);
      r.minStep.push_back(a.bestStep);
      r.finalTrainMse.push_back(a.lastTrainMse);
      summary["agents"][a.name]["seeds"].push_back({{"seed", seed},
                                                    {"minTestMse", a.best},
                                                    {"minTestRmse", a.bestRmse},
                                                    {"minStep", a.bestStep},
                                                    {"trainMseAtMin", a.trainMseAtBest},
                                                    {"finalTrainMse", a.lastTrainMse},
                                                    {"finalTestMse", a.lastTestMse}});
      predictions["agents"][a.name].push_back(a.bestPredictions);
    }
  }

  // ---- Summary ----
  std::ostringstream text;
  text.precision(4);
  text << "perceive: minimum mean test MSE over " << testData.size() << " test sets, "
       << config.seeds << " seeds (mean +- sample std; RMSE of the mean)\n";
  for (auto& [name, r] : result.agents) {
    r.mean = meanOf(r.minTestMse);
    r.spread = spreadOf(r.minTestMse);
    json& s = summary["agents"][name];
    s["minTestMseMean"] = r.mean;
    s["minTestMseSpread"] = r.spread;
    s["minTestRmseOfMean"] = std::sqrt(r.mean);
    s["finalTrainMseMean"] = meanOf(r.finalTrainMse);
    text << "  " << name << (name == "baseline" ? "  " : "") << " " << r.mean << " +- " << r.spread
         << " (RMSE " << std::sqrt(r.mean) << "; seeds:";
    for (double x : r.minTestMse) text << " " << x;
    text << "), final train MSE " << meanOf(r.finalTrainMse) << "\n";
  }
  if (result.agents.count("pretrained")) {
    const auto& p = result.agents["pretrained"];
    const auto& b = result.agents["baseline"];
    std::vector<double> ratios;
    for (size_t i = 0; i < p.minTestMse.size(); ++i)
      ratios.push_back(b.minTestMse[i] / p.minTestMse[i]);
    result.ratio = b.mean / p.mean;
    summary["ratioOfMeans"] = result.ratio;
    summary["ratioPerSeed"] = ratios;
    summary["ratioMean"] = meanOf(ratios);
    summary["ratioSpread"] = spreadOf(ratios);
    text << "  ratio baseline / pretrained: " << result.ratio << " (of the means); per seed "
         << meanOf(ratios) << " +- " << spreadOf(ratios) << " (paper: 0.0696 / 0.0432 = 1.61)\n";
  }
  result.wallSeconds = wall.seconds();
  summary["wallSeconds"] = result.wallSeconds;
  summary["evaluationSeconds"] = evalSeconds;
  summary["trainingSeconds"] = loopClock.seconds() - evalSeconds;
  summary["stepsPerSecond"] = double(totalSteps) / std::max(loopClock.seconds(), 1e-9);
  summary["agentsPerStep"] = agentNames.size();
  writeJsonAtomically(file("summary.json"), summary);
  writeFileAtomically(file("predictions.json"), predictions.dump());
  std::cout << text.str() << std::flush;
  if (options.plot) {
    const std::string problem = runPlotScript("plot_perceive.py", {options.out});
    if (!problem.empty()) progress << "perceive: warning: no PNG figures (" << problem << ")\n";
  }
  progress << "perceive: wrote " << options.out << " in " << formatDuration(result.wallSeconds)
           << "\n";
  return result;
}

}  // namespace perceptfoam
