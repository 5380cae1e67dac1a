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
#include "driver/core/run_folder.hpp"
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
const char* kCheckpointFormat = "perceptfoam perceive checkpoint v1";
// What a finished run leaves (its checkpoint is discarded): a fresh run refuses a folder with one.
const std::vector<std::string> kFinishedFiles = {"summary\\.json", "predictions\\.json",
                                                 ".+_seed[0-9]+\\.json"};

// JSON has no infinity: an agent's "not yet" minimum travels as null.
json finiteOrNull(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }
double infinityIfNull(const json& j) { return j.is_null() ? kInf : j.get<double>(); }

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
  for (Agent& a : agents) a.net->label_standardisation = labelStandardisation(d, c.head.back());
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

// The configuration of this invocation: the file's (or the defaults), --seeds over it. On
// --resume, the checkpoint's, which a given file (or --seeds) must repeat but for the thread
// count and checkpointEvery; `checkpoint` (and the file it came from) is filled then. The learning
// module's threads are set before anything is computed.
PerceiveConfig resolveConfig(const PerceiveOptions& options, const RunFolder& run,
                             std::ostream& progress, json& checkpoint,
                             std::string& checkpointUsed) {
  if (options.tests.empty())
    throw TrainingError("perceive: at least one --test data set is required");
  PerceiveConfig config = options.configPath.empty()
                              ? parsePerceiveConfig(json::object(), "<defaults>")
                              : loadPerceiveConfig(options.configPath);
  if (options.seeds > 0) config.seeds = options.seeds;
  if (!options.resume) {
    run.refuseCheckpoint(kFinishedFiles);
  } else {
    checkpoint = run.readCheckpoint(progress, checkpointUsed);
    const PerceiveConfig saved = parsePerceiveConfig(checkpoint.at("config"), checkpointUsed);
    if (options.configPath.empty()) {
      if (options.seeds > 0 && options.seeds != saved.seeds)
        throw TrainingError("perceive: --seeds " + std::to_string(options.seeds) +
                            " differs from the checkpoint's " + std::to_string(saved.seeds) + " (" +
                            checkpointUsed + ")");
      config = saved;
    } else {
      requireCheckpointConfig(saved.toJson(), config.toJson(), {"threads", "checkpointEvery"},
                              options.configPath, checkpointUsed);
    }
  }
  learning::set_num_threads(config.threads);
  for (const PretrainedAgent& p : options.pretrained)
    if (!fs::exists(p.weights))
      throw TrainingError(p.weights + ": pretrained weights file not found");
  return config;
}

const std::string& requireOut(const PerceiveOptions& options) {
  if (options.out.empty()) throw TrainingError("perceive: --out RUN is required");
  fs::create_directories(options.out);
  return options.out;
}

// One invocation: every seed's agents trained on the same batches (log.jsonl, their weights),
// then summary.json, predictions.json and the figures. The run folder (RunFolder) holds the
// lock, the manifest and the checkpoints; a resumed run goes on from its checkpoint's seed and
// step with the state it holds (networks, optimisers, data order, minima, selected steps).
class PerceiveRun {
 public:
  explicit PerceiveRun(const PerceiveOptions& options)
      : o_(options),
        progress_(options.progress ? *options.progress : std::cerr),
        run_(requireOut(options), "perceive", kCheckpointFormat, options.commandLine, &progress_),
        config_(resolveConfig(options, run_, progress_, checkpoint_, checkpointUsed_)),
        d_(loadPerceiveData(config_, options)),
        logPath_(run_.file("log.jsonl")),
        data_(dataIdentity(d_)) {
    for (const PretrainedAgent& p : o_.pretrained) agentNames_.push_back(p.name);
    agentNames_.push_back("baseline");
    startOutputs();
    if (o_.resume)
      resume();
    else
      start();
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
    for (int k = firstSeed_; k < config_.seeds; ++k)
      if (!trainSeed(k)) {
        result_.wallSeconds = wall_.seconds();
        return result_;  // stopAfterStep: as if killed
      }
    const std::string text = summarise();
    finish(text);
    return result_;
  }

 private:
  std::string file(const std::string& name) const { return run_.file(name); }

  // What a checkpoint must have been made from: every data set's content.
  static json dataIdentity(const PerceiveData& d) {
    json j = {{"train", {{"path", d.train.path}, {"fingerprint", fingerprint(d.train)}}},
              {"tests", json::array()}};
    for (const Series& t : d.tests)
      j["tests"].push_back({{"path", t.path}, {"fingerprint", fingerprint(t)}});
    return j;
  }

  void start() {
    fs::remove(logPath_);
    json manifest = makeManifest(config_.toJson(), config_.seed, o_.commandLine);
    manifest["stage"] = "perceive";
    manifest["pretrained"] = json::object();
    for (const PretrainedAgent& p : o_.pretrained) manifest["pretrained"][p.name] = p.weights;
    manifest.update(dataManifest(d_, config_));
    run_.writeManifest(manifest);
  }

  // The finished seeds' numbers from the checkpoint, the log cut back to what it covers.
  void resume() {
    const json& saved = checkpoint_.at("data");
    const auto fingerprints = [](const json& identity) {
      std::vector<std::uint64_t> f = {identity.at("train").at("fingerprint").get<std::uint64_t>()};
      for (const json& t : identity.at("tests")) f.push_back(t.at("fingerprint"));
      return f;
    };
    if (fingerprints(saved) != fingerprints(data_))
      throw TrainingError("perceive: --train and --test are not the data sets " + checkpointUsed_ +
                          " was made from (" + saved.at("train").at("path").get<std::string>() +
                          " and its " + std::to_string(saved.at("tests").size()) + " tests)");
    if (checkpoint_.at("agentNames").get<std::vector<std::string>>() != agentNames_)
      throw TrainingError("perceive: --pretrained names other agents than " + checkpointUsed_ +
                          " (" + checkpoint_.at("agentNames").dump() + ")");
    const json& completed = checkpoint_.at("completed");
    for (const auto& [name, r] : completed.at("result").items()) {
      PerceiveAgentResult& x = result_.agents[name];
      x.minTestMse = r.at("minTestMse").get<std::vector<double>>();
      x.minStep = r.at("minStep").get<std::vector<int>>();
      x.selectedTestMse = r.at("selectedTestMse").get<std::vector<double>>();
      x.selectedStep = r.at("selectedStep").get<std::vector<int>>();
      x.finalTrainMse = r.at("finalTrainMse").get<std::vector<double>>();
    }
    summary_["agents"] = completed.at("summaryAgents");
    predictions_["agents"] = completed.at("predictionsAgents");
    evalSeconds_ = checkpoint_.at("evaluationSeconds").get<double>();
    firstSeed_ = checkpoint_.at("seedIndex").get<int>();
    const int step = checkpoint_.at("step").get<int>();  // 0 at a seed's start (no agents)
    stepsBefore_ = (long long)firstSeed_ * config_.steps + step;
    const std::uint64_t seed = config_.seed + std::uint64_t(firstSeed_);
    // The earlier seeds' lines, and this seed's up to the checkpoint; at a seed's start, whose
    // step-0 evaluation is made again, none of this seed's.
    const int lastKept = checkpoint_.contains("agents") ? step : -1;
    run_.cutLog("log.jsonl", [&](const json& line) {
      const std::uint64_t s = line.at("seed").get<std::uint64_t>();
      return s < seed || (s == seed && line.at("step").get<int>() <= lastKept);
    });
    run_.recordResume({{"seed", seed},
                       {"step", step},
                       {"checkpoint", checkpointUsed_},
                       {"commandLine", o_.commandLine},
                       {"manifest", makeManifest(json::object(), std::nullopt, o_.commandLine)}});
    progress_ << "perceive: resuming " << o_.out << " at seed " << seed << " step " << step
              << " from " << checkpointUsed_ << "\n";
  }

  // summary.json's and predictions.json's parts known before training: the tests, their labels.
  void startOutputs() {
    const json target = dataManifest(d_, config_)["target"];
    summary_ = {{"agents", json::object()}, {"tests", json::array()}, {"target", target}};
    for (const Series& s : d_.tests) summary_["tests"].push_back(s.name);
    predictions_ = {{"tests", json::object()}, {"agents", json::object()}, {"target", target}};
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

  // Seed config.seed + k: its agents from their start (or from the checkpoint taken inside it),
  // every one on the same batches. Returns false when stopAfterStep stopped it.
  bool trainSeed(int k) {
    const std::uint64_t seed = config_.seed + std::uint64_t(k);
    std::vector<Agent> agents = makeAgents(config_, o_, d_, seed);
    learning::Rng rng(seed ^ 0xD1B54A32D192ED03ULL);
    BatchSchedule schedule(d_.firstStart, d_.lastStart, config_.batchSize / config_.chunks,
                           config_.chunks);
    int step = 0;
    if (k == firstSeed_ && checkpoint_.contains("agents")) {
      restoreAgents(checkpoint_.at("agents"), agents);
      learning::rng_from_json(checkpoint_.at("rng"), rng);
      schedule.fromJson(checkpoint_.at("schedule"));
      step = checkpoint_.at("step").get<int>();
    }
    // A probe's encoder never changes: its states from the restored one are the same.
    if (!config_.trainEncoder && o_.freezeProbeFeatures)
      for (Agent& a : agents) a.frozen = freezeFeatures(*a.net, d_, config_);
    const auto evaluateAll = [&](int at) {
      const Stopwatch evalClock;
      for (Agent& a : agents)
        appendJsonLine(logPath_, evaluateAgent(a, d_, config_, at, seed, schedule.epoch()));
      evalSeconds_ += evalClock.seconds();
    };
    // Only an agent whose encoder trains, or a probe without frozen states, reads the frames.
    const bool allFrozen = std::all_of(agents.begin(), agents.end(),
                                       [](const Agent& a) { return a.frozen != nullptr; });
    if (step == 0) evaluateAll(0);
    int checkpointed = step;
    const bool lastSeed = k + 1 == config_.seeds;
    while (step < config_.steps) {
      ++step;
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
        if (step < config_.steps && step - checkpointed >= config_.checkpointEvery) {
          saveCheckpoint(k, step, &agents, rng, schedule);
          checkpointed = step;
        }
      }
      if (o_.stopAfterStep >= 0 && (long long)k * config_.steps + step >= o_.stopAfterStep &&
          !(lastSeed && step == config_.steps))
        return false;
    }
    for (Agent& a : agents) keepSeed(a, seed);
    // The next seed starts from nothing but the finished seeds' numbers.
    if (!lastSeed) saveCheckpoint(k + 1, 0, nullptr, rng, schedule);
    return true;
  }

  json agentState(Agent& a) const {
    return {{"name", a.name},
            {"net", learning::net_to_json(*a.net)},
            {"adam", a.adam->state_to_json()},
            {"lossSum", a.lossSum},
            {"lossN", a.lossN},
            {"lastTrainMse", a.lastTrainMse},
            {"lastTestMse", a.lastTestMse},
            {"minTest", finiteOrNull(a.minTest)},
            {"minTestRmse", a.minTestRmse},
            {"trainMseAtMin", a.trainMseAtMin},
            {"minStep", a.minStep},
            {"selectedValidation", finiteOrNull(a.selectedValidation)},
            {"selectedTest", finiteOrNull(a.selectedTest)},
            {"selectedStep", a.selectedStep},
            {"selectedPredictions", a.selectedPredictions}};
  }

  void restoreAgents(const json& states, std::vector<Agent>& agents) const {
    for (size_t i = 0; i < agents.size(); ++i) {
      const json& s = states.at(i);
      Agent& a = agents[i];
      learning::load_net_json(s.at("net"), *a.net, checkpointUsed_);
      a.adam->state_from_json(s.at("adam"));
      a.lossSum = s.at("lossSum").get<double>();
      a.lossN = s.at("lossN").get<int>();
      a.lastTrainMse = s.at("lastTrainMse").get<double>();
      a.lastTestMse = s.at("lastTestMse").get<double>();
      a.minTest = infinityIfNull(s.at("minTest"));
      a.minTestRmse = s.at("minTestRmse").get<double>();
      a.trainMseAtMin = s.at("trainMseAtMin").get<double>();
      a.minStep = s.at("minStep").get<int>();
      a.selectedValidation = infinityIfNull(s.at("selectedValidation"));
      a.selectedTest = infinityIfNull(s.at("selectedTest"));
      a.selectedStep = s.at("selectedStep").get<int>();
      a.selectedPredictions = s.at("selectedPredictions");
    }
  }

  // Seed index `k` at `step`: with the agents inside a seed, without them at a seed's start.
  void saveCheckpoint(int k, int step, std::vector<Agent>* agents, const learning::Rng& rng,
                      const BatchSchedule& schedule) {
    json result = json::object();
    for (const auto& [name, r] : result_.agents)
      result[name] = {{"minTestMse", r.minTestMse},
                      {"minStep", r.minStep},
                      {"selectedTestMse", r.selectedTestMse},
                      {"selectedStep", r.selectedStep},
                      {"finalTrainMse", r.finalTrainMse}};
    json ck = {{"format", kCheckpointFormat},
               {"config", config_.toJson()},
               {"data", data_},
               {"agentNames", agentNames_},
               {"seedIndex", k},
               {"step", step},
               {"completed",
                {{"result", result},
                 {"summaryAgents", summary_["agents"]},
                 {"predictionsAgents", predictions_["agents"]}}},
               {"evaluationSeconds", evalSeconds_}};
    if (agents) {
      ck["agents"] = json::array();
      for (Agent& a : *agents) ck["agents"].push_back(agentState(a));
      ck["rng"] = learning::rng_to_json(rng);
      ck["schedule"] = schedule.toJson();
    }
    run_.writeCheckpoint(ck);
  }

  void showProgress(const std::vector<Agent>& agents, std::uint64_t seed, int step, long long done,
                    int epoch) {
    const long long totalSteps = (long long)config_.seeds * config_.steps;
    const double rate = double(done - stepsBefore_) / std::max(loopClock_.seconds(), 1e-9);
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
    summary_["stepsPerSecond"] =
        double(totalSteps - stepsBefore_) / std::max(loopClock_.seconds(), 1e-9);
    summary_["agentsPerStep"] = agentNames_.size();
    writeJsonAtomically(file("summary.json"), summary_);
    writeFileAtomically(file("predictions.json"), predictions_.dump());
    run_.discardCheckpoints();  // the final files hold it all
    result_.finished = true;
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
  const RunFolder run_;
  json checkpoint_;             // read by resolveConfig on --resume
  std::string checkpointUsed_;  // the file it came from (checkpoint.json or .prev)
  const PerceiveConfig config_;
  const PerceiveData d_;
  const std::string logPath_;
  const json data_;                      // dataIdentity: what a checkpoint was made from
  std::vector<std::string> agentNames_;  // the pretrained agents', then "baseline"
  json summary_, predictions_;
  int firstSeed_ = 0;          // the seed index this invocation starts at (a resume's)
  long long stepsBefore_ = 0;  // steps of earlier invocations (for the rate shown)
  PerceiveResult result_;
  Stopwatch loopClock_;  // from the end of the set-up: the training and its evaluations
  double evalSeconds_ = 0;
};

}  // namespace

PerceiveResult runPerceive(const PerceiveOptions& options) { return PerceiveRun(options).run(); }

}  // namespace perceptfoam
