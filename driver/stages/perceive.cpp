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

namespace {

// ---- Targets ----

struct Target {
  std::string name, unit;
  std::vector<double> ofFrame;  // the target at each frame (NaN where it is not defined)
};

// The target series of a data set (config `target`); NaN where undefined (the velocity's ends,
// the forecast's last unit).
Target targetOf(const Series& s, const std::string& name) {
  Target t;
  t.name = name;
  const size_t n = size_t(s.frames());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  t.ofFrame.assign(n, nan);
  if (name == "obstacle_y") {
    t.unit = "D";
    t.ofFrame = s.obstacleY;
  } else if (name == "obstacle_velocity") {
    t.unit = "D per time unit";
    for (size_t i = 1; i + 1 < n; ++i)
      t.ofFrame[i] = (s.obstacleY[i + 1] - s.obstacleY[i - 1]) / (2 * s.sampleInterval);
  } else if (name == "obstacle_cl") {
    t.unit = "lift coefficient";
    t.ofFrame = s.obstacleCl;
  } else if (name == "agent_cd_forecast") {
    t.unit = "drag coefficient";
    const size_t ahead = size_t(std::max(1L, std::lround(1.0 / s.sampleInterval)));
    for (size_t i = 0; i + ahead < n; ++i) {
      double sum = 0;
      for (size_t j = 1; j <= ahead; ++j) sum += s.agentCd[i + j];
      t.ofFrame[i] = sum / double(ahead);
    }
  } else {
    throw TrainingError("perceive: unknown target '" + name + "'");
  }
  return t;
}

// ---- Windows ----

// Scored windows of one series: starts, labels (1, n) in the target's units, label times.
struct Labelled {
  const Series* series = nullptr;
  std::vector<int> starts;
  Mat<float> labels;
  std::vector<double> times;
};

int labelFrame(int start, const PerceiveConfig& c) { return start + c.window - 1 - c.labelLag; }

// Window starts s in [first, last] whose label frame lies in [minLabelFrame, frames) with a
// defined target.
std::vector<int> windowsWithLabels(const Target& target, int first, int last, int stride,
                                   const PerceiveConfig& c, int minLabelFrame = 0) {
  std::vector<int> starts;
  // From the first start whose label frame is not before minLabelFrame, every stride-th.
  for (int s = std::max({first, 0, minLabelFrame - (c.window - 1 - c.labelLag)}); s <= last;
       s += stride) {
    const int f = labelFrame(s, c);
    if (f >= minLabelFrame && f < int(target.ofFrame.size()) &&
        std::isfinite(target.ofFrame[size_t(f)]))
      starts.push_back(s);
  }
  return starts;
}

Labelled labelled(const Series& s, const Target& target, std::vector<int> starts,
                  const PerceiveConfig& c) {
  Labelled l;
  l.series = &s;
  l.starts = std::move(starts);
  l.labels.resize(1, Eigen::Index(l.starts.size()));
  for (size_t i = 0; i < l.starts.size(); ++i) {
    const int frame = labelFrame(l.starts[i], c);
    l.labels(0, Eigen::Index(i)) = float(target.ofFrame[size_t(frame)]);
    l.times.push_back(s.time[size_t(frame)]);
  }
  return l;
}

// Everything the agents train and are scored on.
struct PerceiveData {
  Series train;
  std::vector<Series> tests;
  Target trainTarget;
  int labelledFrames = 0, validationFrames = 0;
  int firstStart = 0, lastStart = 0;  // the training windows
  Labelled trainEval, validation;
  std::vector<Labelled> testData;
  double labelMean = 0, labelStd = 1;  // the head's labels are (label - mean) / std
};

PerceiveData loadPerceiveData(const PerceiveConfig& c, const PerceiveOptions& options) {
  const int w = c.window;
  PerceiveData d;
  const auto checkSet = [&](const Series& s) {
    const int needed = std::max(w, c.labelLag + 1);
    if (s.frames() < needed)
      throw TrainingError(
          s.path + ": has " + std::to_string(s.frames()) + " samples; a window of " +
          std::to_string(w) + " frames with its label " + std::to_string(c.labelLag) +
          " frames before the window's end needs at least " + std::to_string(needed));
    const std::vector<double>& column = c.target == "obstacle_cl"         ? s.obstacleCl
                                        : c.target == "agent_cd_forecast" ? s.agentCd
                                                                          : s.obstacleY;
    const char* columnName = c.target == "obstacle_cl"         ? "obstacle_cl"
                             : c.target == "agent_cd_forecast" ? "agent_cd"
                                                               : "obstacle_y";
    for (double y : column)
      if (!std::isfinite(y))
        throw TrainingError(s.path + ": " + columnName +
                            " has non-finite values (no obstacle in this data set?)");
  };
  d.train = loadSeries(options.train, 0);  // the networks take its tap count
  checkSet(d.train);
  for (const std::string& path : options.tests) {
    d.tests.push_back(loadSeries(path, int(d.train.p.rows())));
    checkSet(d.tests.back());
    if (std::abs(d.tests.back().sampleInterval - d.train.sampleInterval) >
        1e-6 * d.train.sampleInterval)
      throw TrainingError(
          path + ": sample interval " + formatNumber(d.tests.back().sampleInterval) +
          " differs from the training set's " + formatNumber(d.train.sampleInterval));
  }

  // The label budget and its validation slice, in time: [0, split) trains, [split, labelled)
  // selects; no window of one holds a frame or a label of the other.
  d.labelledFrames = d.train.frames();
  if (c.labelUnits > 0) {
    d.labelledFrames = int(std::llround(c.labelUnits / d.train.sampleInterval));
    if (d.labelledFrames > d.train.frames())
      throw TrainingError(options.configPath +
                          ": field 'labelUnits' = " + formatNumber(c.labelUnits) + " exceeds the " +
                          formatNumber(d.train.sampleInterval * d.train.frames()) +
                          " time units of " + d.train.path);
  }
  d.validationFrames = int(std::llround(c.validationFraction * d.labelledFrames));
  const int split = d.labelledFrames - d.validationFrames;
  d.trainTarget = targetOf(d.train, c.target);
  const std::vector<int> trainStarts = windowsWithLabels(d.trainTarget, 0, split - w, 1, c);
  if (trainStarts.empty())
    throw TrainingError(d.train.path + ": no training window of " + std::to_string(w) +
                        " frames with a label fits in its first " + std::to_string(split) +
                        " labelled frames (labelUnits " + formatNumber(c.labelUnits) +
                        ", validationFraction " + formatNumber(c.validationFraction) + ")");
  d.firstStart = trainStarts.front(), d.lastStart = trainStarts.back();
  if (int(trainStarts.size()) != d.lastStart - d.firstStart + 1)
    throw TrainingError(d.train.path + ": the target " + c.target +
                        " is undefined inside the labelled span");
  d.trainEval = labelled(d.train, d.trainTarget,
                         evenlySpaced(d.firstStart, d.lastStart, c.trainEvalWindows), c);
  if (d.validationFrames > 0) {
    d.validation = labelled(
        d.train, d.trainTarget,
        windowsWithLabels(d.trainTarget, split, d.labelledFrames - w, c.evalStride, c, split), c);
    if (d.validation.starts.empty())
      throw TrainingError(d.train.path + ": the validation slice (" +
                          std::to_string(d.validationFrames) + " frames) holds no window of " +
                          std::to_string(w) + " frames with its label (raise validationFraction)");
  }
  for (const Series& s : d.tests) {
    const Target t = targetOf(s, c.target);
    d.testData.push_back(
        labelled(s, t, windowsWithLabels(t, 0, s.frames() - w, c.evalStride, c), c));
    if (d.testData.back().starts.empty())
      throw TrainingError(s.path + ": no window with a defined " + c.target + " label");
  }
  if (c.standardiseLabels) {
    std::vector<double> labels;
    for (int st = d.firstStart; st <= d.lastStart; ++st)
      labels.push_back(d.trainTarget.ofFrame[size_t(labelFrame(st, c))]);
    d.labelMean = meanOf(labels);
    d.labelStd = spreadOf(labels);
    if (!(d.labelStd > 0)) d.labelStd = 1;
  }
  return d;
}

// ---- Agents ----

struct Agent {
  std::string name;
  std::unique_ptr<learning::PerceptionNet<float>> net;
  std::unique_ptr<learning::Adam<float>> adam;
  double lossSum = 0;
  int lossN = 0;
  double lastTrainMse = 0, lastTestMse = 0;
  double minTest = kInf, minTestRmse = 0, trainMseAtMin = 0;
  int minStep = 0;
  double selectedValidation = kInf, selectedTest = kInf;  // without validation: the minimum's
  int selectedStep = 0;
  json selectedPredictions;
};

// Mean squared error in the target's units; `prediction` receives each window's estimate.
double score(const learning::PerceptionNet<float>& net, const Labelled& data, const PerceiveData& d,
             int window, std::vector<double>* prediction) {
  double sum = 0;
  for (size_t i = 0; i < data.starts.size(); i += kEvaluationBatch) {
    const size_t n = std::min<size_t>(kEvaluationBatch, data.starts.size() - i);
    const std::vector<int> part(data.starts.begin() + long(i), data.starts.begin() + long(i + n));
    const auto batch = learning::make_window_batch(data.series->p, part, window);
    const Mat<float> y = net.head_infer(kHead, net.hidden_infer(batch));
    for (size_t b = 0; b < n; ++b) {
      double estimate = double(y(0, Eigen::Index(b)));
      if (d.labelStd != 1 || d.labelMean != 0) estimate = estimate * d.labelStd + d.labelMean;
      const double e = estimate - double(data.labels(0, Eigen::Index(i + b)));
      sum += e * e;
      if (prediction) prediction->push_back(estimate);
    }
  }
  return sum / double(data.starts.size());
}

// The agents of one seed: the pretrained ones from their weights, then the baseline, which
// shares the first one's input standardisation (or fits its own without any).
std::vector<Agent> makeAgents(const PerceiveConfig& c, const PerceiveOptions& options,
                              const PerceiveData& d, std::uint64_t seed) {
  learning::PerceptionConfig netConfig;
  netConfig.taps = int(d.train.p.rows());
  netConfig.heads = {{kHead, c.head, learning::activation_from_string(c.headActivation)}};
  std::vector<Agent> agents;
  for (const PretrainedAgent& p : options.pretrained) {
    Agent a;
    a.name = p.name;
    a.net = std::make_unique<learning::PerceptionNet<float>>(netConfig, seed);
    learning::load_weights(p.weights, *a.net, learning::LoadOptions{{"encoder", "gru"}});
    agents.push_back(std::move(a));
  }
  Agent baseline;
  baseline.name = "baseline";
  baseline.net = std::make_unique<learning::PerceptionNet<float>>(netConfig, seed);
  baseline.net->encoder.standardisation = agents.empty()
                                              ? learning::Standardisation<float>::fit(d.train.p)
                                              : agents.front().net->encoder.standardisation;
  agents.push_back(std::move(baseline));
  const double encoderRate = c.encoderLearningRate > 0 ? c.encoderLearningRate : c.learningRate;
  for (Agent& a : agents) {
    std::vector<learning::ParamGroup<float>> groups;
    if (!c.trainEncoder)
      groups = {{a.net->head_parameters(kHead), c.learningRate, c.weightDecay}};
    else if (encoderRate == c.learningRate)
      groups = {{a.net->parameters(), c.learningRate, c.weightDecay}};
    else
      groups = {{a.net->perception_parameters(), encoderRate, c.weightDecay},
                {a.net->head_parameters(kHead), c.learningRate, c.weightDecay}};
    a.adam = std::make_unique<learning::Adam<float>>(groups);
  }
  return agents;
}

// One optimiser step of one agent on a batch; returns the batch MSE (of the head's labels).
double trainStep(Agent& a, const learning::WindowBatch<float>& batch, const Mat<float>& labels,
                 const PerceiveConfig& c, int step) {
  a.adam->zero_grad();
  const Mat<float> h = c.trainEncoder ? a.net->hidden(batch) : a.net->hidden_infer(batch);
  Mat<float> dy;
  const float loss = learning::mse(a.net->head(kHead, h), labels, &dy);
  if (!std::isfinite(loss))
    throw TrainingError("perceive: the " + a.name + " agent's loss is not finite at step " +
                        std::to_string(step) + " (lower learningRate?)");
  const Mat<float> dh = a.net->head_backward(kHead, dy);
  if (c.trainEncoder) a.net->hidden_backward(dh);
  learning::clip_grad_norm(a.adam->parameters(), c.gradClip > 0 ? c.gradClip : kInf);
  a.adam->step();
  return loss;
}

// Scores one agent everywhere, updates its minimum and its selected step, returns the log line.
json evaluateAgent(Agent& a, const PerceiveData& d, const PerceiveConfig& c, int step,
                   std::uint64_t seed, int epoch) {
  json line = {{"step", step}, {"agent", a.name}, {"seed", seed}, {"epoch", epoch}};
  line["train_loss"] = a.lossN ? json(a.lossSum / a.lossN) : json(nullptr);
  a.lossSum = 0, a.lossN = 0;
  a.lastTrainMse = score(*a.net, d.trainEval, d, c.window, nullptr);
  line["train_mse"] = a.lastTrainMse;
  line["train_rmse"] = std::sqrt(a.lastTrainMse);
  double validation = kInf;
  if (!d.validation.starts.empty()) {
    validation = score(*a.net, d.validation, d, c.window, nullptr);
    line["validation_mse"] = validation;
  }
  json mse = json::object(), rmse = json::object(), pred = json::object();
  double mean = 0;
  for (size_t t = 0; t < d.testData.size(); ++t) {
    std::vector<double> p;
    const double e = score(*a.net, d.testData[t], d, c.window, &p);
    mse[d.tests[t].name] = e;
    rmse[d.tests[t].name] = std::sqrt(e);
    pred[d.tests[t].name] = p;
    mean += e / double(d.testData.size());
  }
  line["test_mse"] = mse;
  line["test_rmse"] = rmse;
  line["test_mse_mean"] = mean;
  line["test_rmse_mean"] = std::sqrt(mean);
  a.lastTestMse = mean;
  if (mean < a.minTest)
    a.minTest = mean, a.minStep = step, a.minTestRmse = std::sqrt(mean),
    a.trainMseAtMin = a.lastTrainMse;
  // The selected step: minimum validation MSE, or without validation the test minimum.
  const bool selected =
      d.validation.starts.empty() ? a.minStep == step : validation < a.selectedValidation;
  if (selected) {
    a.selectedValidation = validation, a.selectedTest = mean, a.selectedStep = step;
    a.selectedPredictions = {
        {"seed", seed}, {"step", step}, {"test_mse", mse}, {"prediction", pred}};
  }
  return line;
}

// Ratios baseline / agent of per-seed errors: of the means, per seed, their mean and spread.
json ratios(const std::vector<double>& baseline, const std::vector<double>& agent) {
  std::vector<double> perSeed;
  for (size_t i = 0; i < agent.size(); ++i) perSeed.push_back(baseline[i] / agent[i]);
  return {{"ofMeans", meanOf(baseline) / meanOf(agent)},
          {"perSeed", perSeed},
          {"mean", meanOf(perSeed)},
          {"spread", spreadOf(perSeed)}};
}

json dataManifest(const PerceiveData& d, const PerceiveConfig& c) {
  json m = {{"train",
             {{"path", d.train.path},
              {"samples", d.train.frames()},
              {"labelledFrames", d.labelledFrames},
              {"validationFrames", d.validationFrames},
              {"trainingWindows", d.lastStart - d.firstStart + 1},
              {"validationWindows", d.validation.starts.size()},
              {"manifest", d.train.manifest}}},
            {"target",
             {{"name", c.target},
              {"unit", d.trainTarget.unit},
              {"labelMean", d.labelMean},
              {"labelStd", d.labelStd}}}};
  for (size_t t = 0; t < d.tests.size(); ++t)
    m["tests"].push_back({{"path", d.tests[t].path},
                          {"name", d.tests[t].name},
                          {"samples", d.tests[t].frames()},
                          {"scoredWindows", d.testData[t].starts.size()},
                          {"manifest", d.tests[t].manifest}});
  return m;
}

}  // namespace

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
  for (const PretrainedAgent& p : options.pretrained)
    if (!fs::exists(p.weights))
      throw TrainingError(p.weights + ": pretrained weights file not found");
  const PerceiveData d = loadPerceiveData(config, options);
  const int w = config.window;

  // ---- Output folder and manifest ----
  fs::create_directories(options.out);
  const auto file = [&](const std::string& name) {
    return (fs::path(options.out) / name).string();
  };
  const std::string logPath = file("log.jsonl");
  fs::remove(logPath);
  json manifest = makeManifest(config.toJson(), config.seed, options.commandLine);
  manifest["stage"] = "perceive";
  manifest["pretrained"] = json::object();
  for (const PretrainedAgent& p : options.pretrained) manifest["pretrained"][p.name] = p.weights;
  manifest.update(dataManifest(d, config));
  writeJsonAtomically(file("manifest.json"), manifest);
  std::vector<std::string> agentNames;
  for (const PretrainedAgent& p : options.pretrained) agentNames.push_back(p.name);
  agentNames.push_back("baseline");

  progress << "perceive: " << d.train.path << ": target " << config.target << ", "
           << (d.lastStart - d.firstStart + 1) << " training windows in the first "
           << d.labelledFrames << " frames (" << d.validation.starts.size()
           << " validation windows in the last " << d.validationFrames << "); " << d.testData.size()
           << " test sets (" << d.testData[0].starts.size() << " windows in " << d.tests[0].name
           << "); " << config.seeds << " seeds x " << agentNames.size() << " agents x "
           << config.steps << " steps, window " << w << ", label lag " << config.labelLag << "\n";

  PerceiveResult result;
  json summary = {
      {"agents", json::object()}, {"tests", json::array()}, {"target", manifest["target"]}};
  for (const Series& s : d.tests) summary["tests"].push_back(s.name);
  json predictions = {
      {"tests", json::object()}, {"agents", json::object()}, {"target", manifest["target"]}};
  for (size_t t = 0; t < d.tests.size(); ++t) {
    predictions["tests"][d.tests[t].name] = {{"time", d.tests[t].time},
                                             {"obstacle_y", d.tests[t].obstacleY},
                                             {"label_time", d.testData[t].times}};
    if (config.target != "obstacle_y") {
      std::vector<double> labels(size_t(d.testData[t].labels.cols()));
      for (size_t i = 0; i < labels.size(); ++i)
        labels[i] = d.testData[t].labels(0, Eigen::Index(i));
      predictions["tests"][d.tests[t].name]["label"] = labels;
    }
  }

  // ---- Training: every agent on the same batches ----
  const long long totalSteps = (long long)config.seeds * config.steps;
  const Stopwatch loopClock;
  double evalSeconds = 0;
  for (int k = 0; k < config.seeds; ++k) {
    const std::uint64_t seed = config.seed + std::uint64_t(k);
    std::vector<Agent> agents = makeAgents(config, options, d, seed);
    learning::Rng rng(seed ^ 0xD1B54A32D192ED03ULL);
    BatchSchedule schedule(d.firstStart, d.lastStart, config.batchSize / config.chunks,
                           config.chunks);
    const auto evaluateAll = [&](int step) {
      const Stopwatch evalClock;
      for (Agent& a : agents)
        appendJsonLine(logPath, evaluateAgent(a, d, config, step, seed, schedule.epoch()));
      evalSeconds += evalClock.seconds();
    };
    evaluateAll(0);
    for (int step = 1; step <= config.steps; ++step) {
      const std::vector<int> starts = schedule.next(rng);
      const auto batch = learning::make_window_batch(d.train.p, starts, w);
      Mat<float> labels(1, Eigen::Index(starts.size()));
      for (size_t b = 0; b < starts.size(); ++b) {
        const double label = d.trainTarget.ofFrame[size_t(labelFrame(starts[b], config))];
        labels(0, Eigen::Index(b)) =
            config.standardiseLabels ? float((label - d.labelMean) / d.labelStd) : float(label);
      }
      for (Agent& a : agents) a.lossSum += trainStep(a, batch, labels, config, step), ++a.lossN;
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
               << " (selected " << a.selectedTest << ")";
        text << " | " << rate << " steps/s, ETA "
             << formatDuration(double(totalSteps - done) / rate) << "\n";
        progress << text.str() << std::flush;
      }
    }
    for (Agent& a : agents) {
      learning::save_weights(file(a.name + "_seed" + std::to_string(seed) + ".json"), *a.net);
      PerceiveAgentResult& r = result.agents[a.name];
      r.minTestMse.push_back(a.minTest);
      r.minStep.push_back(a.minStep);
      r.selectedTestMse.push_back(a.selectedTest);
      r.selectedStep.push_back(a.selectedStep);
      r.finalTrainMse.push_back(a.lastTrainMse);
      json seedLine = {{"seed", seed},
                       {"minTestMse", a.minTest},
                       {"minTestRmse", a.minTestRmse},
                       {"minStep", a.minStep},
                       {"selectedTestMse", a.selectedTest},
                       {"selectedStep", a.selectedStep},
                       {"trainMseAtMin", a.trainMseAtMin},
                       {"finalTrainMse", a.lastTrainMse},
                       {"finalTestMse", a.lastTestMse}};
      if (!d.validation.starts.empty()) seedLine["selectedValidationMse"] = a.selectedValidation;
      summary["agents"][a.name]["seeds"].push_back(seedLine);
      predictions["agents"][a.name].push_back(a.selectedPredictions);
    }
  }

  // ---- Summary ----
  std::ostringstream text;
  text.precision(4);
  text << "perceive: mean test MSE (" << d.trainTarget.unit << "^2) over " << d.testData.size()
       << " test sets, " << config.seeds << " seeds, at the step selected "
       << (d.validation.starts.empty() ? "on the test sets (their minimum, as the paper)"
                                       : "on validation (the minimum over training beside it)")
       << "\n";
  for (auto& [name, r] : result.agents) {
    r.mean = meanOf(r.minTestMse);
    r.spread = spreadOf(r.minTestMse);
    json& s = summary["agents"][name];
    s["minTestMseMean"] = r.mean;
    s["minTestMseSpread"] = r.spread;
    s["minTestRmseOfMean"] = std::sqrt(r.mean);
    s["selectedTestMseMean"] = meanOf(r.selectedTestMse);
    s["selectedTestMseSpread"] = spreadOf(r.selectedTestMse);
    s["finalTrainMseMean"] = meanOf(r.finalTrainMse);
    text << "  " << name << ": selected " << meanOf(r.selectedTestMse) << " +- "
         << spreadOf(r.selectedTestMse) << ", minimum " << r.mean << " +- " << r.spread << " (RMSE "
         << std::sqrt(r.mean) << "; seeds:";
    for (double x : r.minTestMse) text << " " << x;
    text << "), final train MSE " << meanOf(r.finalTrainMse) << "\n";
  }
  const PerceiveAgentResult& b = result.agents["baseline"];
  for (const PretrainedAgent& p : options.pretrained) {
    const PerceiveAgentResult& a = result.agents[p.name];
    summary["ratios"][p.name] = {{"selected", ratios(b.selectedTestMse, a.selectedTestMse)},
                                 {"minimum", ratios(b.minTestMse, a.minTestMse)}};
    text << "  ratio baseline / " << p.name << ": selected "
         << summary["ratios"][p.name]["selected"]["ofMeans"].get<double>() << ", minimum "
         << summary["ratios"][p.name]["minimum"]["ofMeans"].get<double>()
         << " (of the means; paper: 0.0696 / 0.0432 = 1.61)\n";
  }
  if (!options.pretrained.empty()) {  // the first pretrained agent's, as before several existed
    const json& first = summary["ratios"][options.pretrained.front().name]["minimum"];
    result.ratio = first["ofMeans"].get<double>();
    summary["ratioOfMeans"] = result.ratio;
    summary["ratioPerSeed"] = first["perSeed"];
    summary["ratioMean"] = first["mean"];
    summary["ratioSpread"] = first["spread"];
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
