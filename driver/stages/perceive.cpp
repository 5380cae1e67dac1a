// `driver perceive` (perceive.hpp): the agents (pretrained encoders and the baseline) trained on
// the same batches, scored on validation and the tests, and the summary of their errors.
#include "driver/stages/perceive.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>

#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/stages/perceive_data.hpp"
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

// The hidden states of a probe's windows. With the encoder and the GRU frozen (trainEncoder
// false) a window's state never changes, so it is computed once instead of at every step and
// every evaluation. A state computed in another batch agrees to float rounding, not to the bit
// (the product kernels' tails sum in another order: tests/learning/network_test.cpp), so a probe
// run with them is an equally exact run, not a bit-copy of one without them.
struct FrozenFeatures {
  Mat<float> training;                               // column s - firstStart: window s
  std::map<const Labelled*, Mat<float>> evaluation;  // a scored set's windows, in its order
};

struct Agent {
  std::string name;
  std::unique_ptr<learning::PerceptionNet<float>> net;
  std::unique_ptr<learning::Adam<float>> adam;
  std::unique_ptr<FrozenFeatures> frozen;  // null while the encoder trains
  double lossSum = 0;
  int lossN = 0;
  double lastTrainMse = 0, lastTestMse = 0;
  double minTest = kInf, minTestRmse = 0, trainMseAtMin = 0;
  int minStep = 0;
  double selectedValidation = kInf, selectedTest = kInf;  // without validation: the minimum's
  int selectedStep = 0;
  json selectedPredictions;
};

// The hidden states of a set's windows, computed in the slices of kEvaluationBatch that `score`
// scores (so a probe's frozen states equal the ones score would compute, to the bit).
Mat<float> hiddenStates(const learning::PerceptionNet<float>& net, const Labelled& data,
                        int window) {
  Mat<float> h(net.config().hidden, Eigen::Index(data.starts.size()));
  for (size_t i = 0; i < data.starts.size(); i += kEvaluationBatch) {
    const size_t n = std::min<size_t>(kEvaluationBatch, data.starts.size() - i);
    const std::vector<int> part(data.starts.begin() + long(i), data.starts.begin() + long(i + n));
    h.middleCols(Eigen::Index(i), Eigen::Index(n)) =
        net.hidden_infer(learning::make_window_batch(data.series->p, part, window));
  }
  return h;
}

// Mean squared error in the target's units; `prediction` receives each window's estimate.
// `frozen`: the windows' hidden states, computed once (FrozenFeatures), instead of here.
double score(const learning::PerceptionNet<float>& net, const Labelled& data, const PerceiveData& d,
             int window, std::vector<double>* prediction, const Mat<float>* frozen = nullptr) {
  const Mat<float> computed = frozen ? Mat<float>() : hiddenStates(net, data, window);
  const Mat<float>& hidden = frozen ? *frozen : computed;
  double sum = 0;
  for (size_t i = 0; i < data.starts.size(); i += kEvaluationBatch) {
    const size_t n = std::min<size_t>(kEvaluationBatch, data.starts.size() - i);
    const Mat<float> h = hidden.middleCols(Eigen::Index(i), Eigen::Index(n));
    const Mat<float> y = net.head_infer(kHead, h);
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

// The frozen features of a probe's agent (see FrozenFeatures).
std::unique_ptr<FrozenFeatures> freezeFeatures(const learning::PerceptionNet<float>& net,
                                               const PerceiveData& d, const PerceiveConfig& c) {
  auto f = std::make_unique<FrozenFeatures>();
  Labelled training;
  training.series = &d.train;
  for (int s = d.firstStart; s <= d.lastStart; ++s) training.starts.push_back(s);
  f->training = hiddenStates(net, training, c.window);
  for (const Labelled* data : {&d.trainEval, &d.validation})
    f->evaluation[data] = hiddenStates(net, *data, c.window);
  for (const Labelled& t : d.testData) f->evaluation[&t] = hiddenStates(net, t, c.window);
  return f;
}

// Columns `starts` - first of the frozen training states.
Mat<float> frozenBatch(const FrozenFeatures& f, const std::vector<int>& starts, int first) {
  Mat<float> h(f.training.rows(), Eigen::Index(starts.size()));
  for (size_t b = 0; b < starts.size(); ++b)
    h.col(Eigen::Index(b)) = f.training.col(starts[b] - first);
  return h;
}

// One optimiser step of one agent on a batch; returns the batch MSE (of the head's labels).
double trainStep(Agent& a, const learning::WindowBatch<float>& batch, const Mat<float>& labels,
                 const std::vector<int>& starts, const PerceiveData& d, const PerceiveConfig& c,
                 int step) {
  a.adam->zero_grad();
  const Mat<float> h = c.trainEncoder ? a.net->hidden(batch)
                       : a.frozen     ? frozenBatch(*a.frozen, starts, d.firstStart)
                                      : a.net->hidden_infer(batch);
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
  const auto frozenOf = [&](const Labelled& data) {
    return a.frozen ? &a.frozen->evaluation.at(&data) : nullptr;
  };
  a.lastTrainMse = score(*a.net, d.trainEval, d, c.window, nullptr, frozenOf(d.trainEval));
  line["train_mse"] = a.lastTrainMse;
  line["train_rmse"] = std::sqrt(a.lastTrainMse);
  double validation = kInf;
  if (!d.validation.starts.empty()) {
    validation = score(*a.net, d.validation, d, c.window, nullptr, frozenOf(d.validation));
    line["validation_mse"] = validation;
  }
  json mse = json::object(), rmse = json::object(), pred = json::object();
  double mean = 0;
  for (size_t t = 0; t < d.testData.size(); ++t) {
    std::vector<double> p;
    const double e = score(*a.net, d.testData[t], d, c.window, &p, frozenOf(d.testData[t]));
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

// The configuration of this invocation: the file's (or the defaults), --seeds over it; the
// learning module's threads set before anything is computed.
PerceiveConfig resolveConfig(const PerceiveOptions& options) {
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
  return config;
}

// One invocation: every seed's agents trained on the same batches (log.jsonl, their weights),
// then summary.json, predictions.json and the figures.
class PerceiveRun {
 public:
  explicit PerceiveRun(const PerceiveOptions& options)
      : o_(options),
        progress_(options.progress ? *options.progress : std::cerr),
        config_(resolveConfig(options)),
        d_(loadPerceiveData(config_, options)),
        logPath_(file("log.jsonl")) {
    for (const PretrainedAgent& p : o_.pretrained) agentNames_.push_back(p.name);
    agentNames_.push_back("baseline");
    writeManifest();
    startOutputs();
  }

  PerceiveResult run() {
    progress_ << "perceive: " << d_.train.path << ": target " << config_.target << ", "
              << (d_.lastStart - d_.firstStart + 1) << " training windows in the first "
              << d_.labelledFrames << " frames (" << d_.validation.starts.size()
              << " validation windows in the last " << d_.validationFrames << "); "
              << d_.testData.size() << " test sets (" << d_.testData[0].starts.size()
              << " windows in " << d_.tests[0].name << "); " << config_.seeds << " seeds x "
              << agentNames_.size() << " agents x " << config_.steps << " steps, window "
              << config_.window << ", label lag " << config_.labelLag << "\n";
    for (int k = 0; k < config_.seeds; ++k) trainSeed(k);
    const std::string text = summarise();
    finish(text);
    return result_;
  }

 private:
  std::string file(const std::string& name) const { return (fs::path(o_.out) / name).string(); }

  void writeManifest() {
    fs::create_directories(o_.out);
    fs::remove(logPath_);
    manifest_ = makeManifest(config_.toJson(), config_.seed, o_.commandLine);
    manifest_["stage"] = "perceive";
    manifest_["pretrained"] = json::object();
    for (const PretrainedAgent& p : o_.pretrained) manifest_["pretrained"][p.name] = p.weights;
    manifest_.update(dataManifest(d_, config_));
    writeJsonAtomically(file("manifest.json"), manifest_);
  }

  // summary.json's and predictions.json's parts known before training: the tests, their labels.
  void startOutputs() {
    summary_ = {
        {"agents", json::object()}, {"tests", json::array()}, {"target", manifest_["target"]}};
    for (const Series& s : d_.tests) summary_["tests"].push_back(s.name);
    predictions_ = {
        {"tests", json::object()}, {"agents", json::object()}, {"target", manifest_["target"]}};
    for (size_t t = 0; t < d_.tests.size(); ++t) {
      predictions_["tests"][d_.tests[t].name] = {{"time", d_.tests[t].time},
                                                 {"obstacle_y", d_.tests[t].obstacleY},
                                                 {"label_time", d_.testData[t].times}};
      if (config_.target != "obstacle_y") {
        std::vector<double> labels(size_t(d_.testData[t].labels.cols()));
        for (size_t i = 0; i < labels.size(); ++i)
          labels[i] = d_.testData[t].labels(0, Eigen::Index(i));
        predictions_["tests"][d_.tests[t].name]["label"] = labels;
      }
    }
  }

  // The labels of a batch, standardised when the config says so.
  Mat<float> batchLabels(const std::vector<int>& starts) const {
    Mat<float> labels(1, Eigen::Index(starts.size()));
    for (size_t b = 0; b < starts.size(); ++b) {
      const double label = d_.trainTarget.ofFrame[size_t(labelFrame(starts[b], config_))];
      labels(0, Eigen::Index(b)) =
          config_.standardiseLabels ? float((label - d_.labelMean) / d_.labelStd) : float(label);
    }
    return labels;
  }

  // Seed config.seed + k: its agents from their start, every one on the same batches.
  void trainSeed(int k) {
    const std::uint64_t seed = config_.seed + std::uint64_t(k);
    std::vector<Agent> agents = makeAgents(config_, o_, d_, seed);
    if (!config_.trainEncoder && o_.freezeProbeFeatures)
      for (Agent& a : agents) a.frozen = freezeFeatures(*a.net, d_, config_);
    learning::Rng rng(seed ^ 0xD1B54A32D192ED03ULL);
    BatchSchedule schedule(d_.firstStart, d_.lastStart, config_.batchSize / config_.chunks,
                           config_.chunks);
    const auto evaluateAll = [&](int step) {
      const Stopwatch evalClock;
      for (Agent& a : agents)
        appendJsonLine(logPath_, evaluateAgent(a, d_, config_, step, seed, schedule.epoch()));
      evalSeconds_ += evalClock.seconds();
    };
    // Only an agent whose encoder trains, or a probe without frozen states, reads the frames.
    const bool allFrozen = std::all_of(agents.begin(), agents.end(),
                                       [](const Agent& a) { return a.frozen != nullptr; });
    evaluateAll(0);
    for (int step = 1; step <= config_.steps; ++step) {
      const std::vector<int> starts = schedule.next(rng);
      const auto batch = allFrozen
                             ? learning::WindowBatch<float>{}
                             : learning::make_window_batch(d_.train.p, starts, config_.window);
      const Mat<float> labels = batchLabels(starts);
      for (Agent& a : agents)
        a.lossSum += trainStep(a, batch, labels, starts, d_, config_, step), ++a.lossN;
      if (step % config_.evalEvery == 0 || step == config_.steps) {
        evaluateAll(step);
        showProgress(agents, seed, step, (long long)k * config_.steps + step, schedule.epoch());
      }
    }
    for (Agent& a : agents) keepSeed(a, seed);
  }

  void showProgress(const std::vector<Agent>& agents, std::uint64_t seed, int step, long long done,
                    int epoch) {
    const long long totalSteps = (long long)config_.seeds * config_.steps;
    const double rate = double(done) / std::max(loopClock_.seconds(), 1e-9);
    std::ostringstream text;
    text.precision(4);
    text << "perceive: seed " << seed << " step " << step << "/" << config_.steps << " epoch "
         << epoch;
    for (const Agent& a : agents)
      text << " | " << a.name << " train " << a.lastTrainMse << " test " << a.lastTestMse
           << " (selected " << a.selectedTest << ")";
    text << " | " << rate << " steps/s, ETA " << formatDuration(double(totalSteps - done) / rate)
         << "\n";
    progress_ << text.str() << std::flush;
  }

  // An agent's weights and its seed's numbers in the result, the summary and the predictions.
  void keepSeed(const Agent& a, std::uint64_t seed) {
    learning::save_weights(file(a.name + "_seed" + std::to_string(seed) + ".json"), *a.net);
    PerceiveAgentResult& r = result_.agents[a.name];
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
    if (!d_.validation.starts.empty()) seedLine["selectedValidationMse"] = a.selectedValidation;
    summary_["agents"][a.name]["seeds"].push_back(seedLine);
    predictions_["agents"][a.name].push_back(a.selectedPredictions);
  }

  // The summary over seeds (means, spreads, ratios baseline / agent); returns its text.
  std::string summarise() {
    std::ostringstream text;
    text.precision(4);
    text << "perceive: mean test MSE (" << d_.trainTarget.unit << "^2) over " << d_.testData.size()
         << " test sets, " << config_.seeds << " seeds, at the step selected "
         << (d_.validation.starts.empty() ? "on the test sets (their minimum, as the paper)"
                                          : "on validation (the minimum over training beside it)")
         << "\n";
    for (auto& [name, r] : result_.agents) {
      r.mean = meanOf(r.minTestMse);
      r.spread = spreadOf(r.minTestMse);
      json& s = summary_["agents"][name];
      s["minTestMseMean"] = r.mean;
      s["minTestMseSpread"] = r.spread;
      s["minTestRmseOfMean"] = std::sqrt(r.mean);
      s["selectedTestMseMean"] = meanOf(r.selectedTestMse);
      s["selectedTestMseSpread"] = spreadOf(r.selectedTestMse);
      s["finalTrainMseMean"] = meanOf(r.finalTrainMse);
      text << "  " << name << ": selected " << meanOf(r.selectedTestMse) << " +- "
           << spreadOf(r.selectedTestMse) << ", minimum " << r.mean << " +- " << r.spread
           << " (RMSE " << std::sqrt(r.mean) << "; seeds:";
      for (double x : r.minTestMse) text << " " << x;
      text << "), final train MSE " << meanOf(r.finalTrainMse) << "\n";
    }
    const PerceiveAgentResult& b = result_.agents["baseline"];
    for (const PretrainedAgent& p : o_.pretrained) {
      const PerceiveAgentResult& a = result_.agents[p.name];
      summary_["ratios"][p.name] = {{"selected", ratios(b.selectedTestMse, a.selectedTestMse)},
                                    {"minimum", ratios(b.minTestMse, a.minTestMse)}};
      text << "  ratio baseline / " << p.name << ": selected "
           << summary_["ratios"][p.name]["selected"]["ofMeans"].get<double>() << ", minimum "
           << summary_["ratios"][p.name]["minimum"]["ofMeans"].get<double>()
           << " (of the means; paper: 0.0696 / 0.0432 = 1.61)\n";
    }
    if (!o_.pretrained.empty()) {  // the first pretrained agent's, as before several existed
      const json& first = summary_["ratios"][o_.pretrained.front().name]["minimum"];
      result_.ratio = first["ofMeans"].get<double>();
      summary_["ratioOfMeans"] = result_.ratio;
      summary_["ratioPerSeed"] = first["perSeed"];
      summary_["ratioMean"] = first["mean"];
      summary_["ratioSpread"] = first["spread"];
    }
    return text.str();
  }

  void finish(const std::string& text) {
    const long long totalSteps = (long long)config_.seeds * config_.steps;
    result_.wallSeconds = wall_.seconds();
    summary_["wallSeconds"] = result_.wallSeconds;
    summary_["evaluationSeconds"] = evalSeconds_;
    summary_["trainingSeconds"] = loopClock_.seconds() - evalSeconds_;
    summary_["stepsPerSecond"] = double(totalSteps) / std::max(loopClock_.seconds(), 1e-9);
    summary_["agentsPerStep"] = agentNames_.size();
    writeJsonAtomically(file("summary.json"), summary_);
    writeFileAtomically(file("predictions.json"), predictions_.dump());
    std::cout << text << std::flush;
    if (o_.plot) {
      const std::string problem = runPlotScript("plot_perceive.py", {o_.out});
      if (!problem.empty()) progress_ << "perceive: warning: no PNG figures (" << problem << ")\n";
    }
    progress_ << "perceive: wrote " << o_.out << " in " << formatDuration(result_.wallSeconds)
              << "\n";
  }

  const PerceiveOptions& o_;
  std::ostream& progress_;
  const Stopwatch wall_;
  const PerceiveConfig config_;
  const PerceiveData d_;
  const std::string logPath_;
  std::vector<std::string> agentNames_;  // the pretrained agents', then "baseline"
  json manifest_, summary_, predictions_;
  PerceiveResult result_;
  Stopwatch loopClock_;  // from the end of the set-up: the training and its evaluations
  double evalSeconds_ = 0;
};

}  // namespace

PerceiveResult runPerceive(const PerceiveOptions& options) { return PerceiveRun(options).run(); }

}  // namespace perceptfoam
