#include "driver/stages/pretrain.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>

#include "driver/core/config_schema.hpp"
#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/run_folder.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/adam.h"
#include "learning/pretrain.h"
#include "learning/state_dict.h"
#include "learning/threads.h"

namespace perceptfoam {
namespace fs = std::filesystem;
using learning::Mat;
using nlohmann::json;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kFuture = 2;             // z_{t+h}, z_{t+2h} (h = horizon)
constexpr int kEvaluationBatch = 256;  // windows per validation forward
const char* kCheckpointFormat = "perceptfoam pretrain checkpoint v1";

}  // namespace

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

namespace {

double learningRateAt(const PretrainConfig& c, int step) {  // step: 0-based index of the update
  if (step < c.warmupSteps) return c.learningRate * double(step + 1) / double(c.warmupSteps);
  if (c.lrSchedule == "cosine") {
    const double span = std::max(1, c.steps - c.warmupSteps);
    return c.learningRate * 0.5 * (1.0 + std::cos(M_PI * double(step - c.warmupSteps) / span));
  }
  return c.learningRate;
}

struct Accumulator {
  double loss = 0, cos1 = 0, cos2 = 0, collapse = 0, gradNorm = 0;
  int n = 0;
  void add(const learning::PretrainStats& s, double g) {
    loss += s.loss, cos1 += s.cosine1, cos2 += s.cosine2, collapse += s.collapse, gradNorm += g;
    ++n;
  }
};

learning::PretrainStats evaluate(const learning::PerceptionNet<float>& net,
                                 const Mat<float>& series, const std::vector<int>& starts,
                                 int window, int horizon, learning::TargetMode mode,
                                 const learning::SpatialEncoder<float>* ema) {
  learning::PretrainStats total;
  size_t done = 0;
  for (size_t i = 0; i < starts.size(); i += kEvaluationBatch) {
    const size_t n = std::min<size_t>(kEvaluationBatch, starts.size() - i);
    const std::vector<int> part(starts.begin() + long(i), starts.begin() + long(i + n));
    const auto batch = learning::make_window_batch(series, part, window, kFuture, true, horizon);
    const learning::PretrainStats s = learning::pretrain_evaluate(net, batch, mode, ema);
    total.loss += s.loss * double(n), total.cosine1 += s.cosine1 * double(n);
    total.cosine2 += s.cosine2 * double(n), total.collapse += s.collapse * double(n);
    total.persistence1 += s.persistence1 * double(n);
    total.persistence2 += s.persistence2 * double(n);
    done += n;
  }
  if (done) {
    total.loss /= double(done), total.cosine1 /= double(done);
    total.cosine2 /= double(done), total.collapse /= double(done);
    total.persistence1 /= double(done), total.persistence2 /= double(done);
  }
  return total;
}

// The config of this invocation: the file's (or the defaults) for a fresh run; on --resume the
// checkpoint's, of which a given file may change only the length (constant schedule) and the
// thread count. Fills `checkpoint` (and the file it came from) on --resume.
PretrainConfig resolveConfig(const PretrainOptions& options, const RunFolder& run,
                             std::ostream& progress, json& checkpoint,
                             std::string& checkpointUsed) {
  PretrainConfig config = options.configPath.empty()
                              ? parsePretrainConfig(json::object(), "<defaults>")
                              : loadPretrainConfig(options.configPath);
  if (!options.resume) {
    run.refuseCheckpoint();
    return config;
  }
  checkpoint = run.readCheckpoint(progress, checkpointUsed);
  const PretrainConfig saved = parsePretrainConfig(checkpoint.at("config"), checkpointUsed);
  if (options.configPath.empty()) return saved;
  json a = saved.toJson(), b = config.toJson();
  a.erase("threads"), b.erase("threads");
  if (saved.lrSchedule == "constant") a.erase("steps"), b.erase("steps");
  for (auto it = a.begin(); it != a.end(); ++it)
    if (b[it.key()] != it.value())
      throw TrainingError(options.configPath + ": field '" + it.key() +
                          "' = " + b[it.key()].dump() + " differs from the checkpoint's " +
                          it.value().dump() + " (" + checkpointUsed + ")");
  return config;
}

// The series split in time: the first frames train, the last validationFraction validate, and no
// window (with its targets) crosses the split.
struct PretrainSplit {
  Series series;
  int trainFrames = 0, validationFrames = 0;
  int span = 0;  // frames from a window's first to its last target
  Mat<float> train, validation;
  std::vector<int> validationStarts;  // the scored validation windows
};

PretrainSplit splitInTime(const std::string& path, const PretrainConfig& config) {
  PretrainSplit d;
  d.series = loadSeries(path, 0);  // the network takes its tap count
  const int frames = d.series.frames();
  d.validationFrames = int(std::llround(config.validationFraction * frames));
  d.trainFrames = frames - d.validationFrames;
  d.span = config.window + config.horizon * kFuture;
  if (d.trainFrames < d.span)
    throw TrainingError(path + ": a window of " + std::to_string(config.window) + " frames plus " +
                        std::to_string(kFuture) + " targets" +
                        (config.horizon > 1 ? " " + std::to_string(config.horizon) + " frames apart"
                                            : std::string()) +
                        " needs " + std::to_string(d.span) + " frames, the training split has " +
                        std::to_string(d.trainFrames) + " (" + std::to_string(frames) +
                        " samples, validationFraction " + formatNumber(config.validationFraction) +
                        ")");
  if (d.validationFrames > 0 && d.validationFrames < d.span)
    throw TrainingError(
        path + ": the validation split has " + std::to_string(d.validationFrames) +
        " frames, a window needs " + std::to_string(d.span) +
        " (raise validationFraction, shorten the window, or set validationFraction 0)");
  d.train = d.series.p.leftCols(d.trainFrames);
  d.validation = d.series.p.rightCols(d.validationFrames);
  if (d.validationFrames)
    d.validationStarts = evenlySpaced(0, d.validationFrames - d.span, config.validationWindows);
  return d;
}

}  // namespace

json PretrainConfig::toJson() const { return pretrainConfigSchema().toJson(*this); }

PretrainConfig parsePretrainConfig(const json& j, const std::string& source) {
  return pretrainConfigSchema().parse(j, source);
}

PretrainConfig loadPretrainConfig(const std::string& path) {
  return pretrainConfigSchema().load(path);
}

PretrainResult runPretrain(const PretrainOptions& options) {
  std::ostream& progress = options.progress ? *options.progress : std::cerr;
  const Stopwatch wall;
  if (options.out.empty()) throw TrainingError("pretrain: --out RUN is required");
  fs::create_directories(options.out);
  const RunFolder run(options.out, "pretrain", kCheckpointFormat);
  const auto file = [&](const char* name) { return run.file(name); };
  const std::string lossPath = file("loss.jsonl");

  json checkpoint;
  std::string checkpointUsed;
  const PretrainConfig config = resolveConfig(options, run, progress, checkpoint, checkpointUsed);
  learning::set_num_threads(config.threads);

  // ---- Data and the split in time ----
  const PretrainSplit split = splitInTime(options.data, config);
  const Series& series = split.series;
  const int frames = series.frames();
  const int trainFrames = split.trainFrames, validationFrames = split.validationFrames;
  const Mat<float>& train = split.train;
  const Mat<float>& validation = split.validation;
  const std::vector<int>& validationStarts = split.validationStarts;
  const int span = split.span;

  // ---- Model, optimiser, data order ----
  const learning::TargetMode mode = learning::target_mode_from_string(config.target);
  learning::PerceptionConfig architecture;
  architecture.taps = int(series.p.rows());
  // The pretraining heads predict z, whose length follows from the tap count (50 for 200 taps).
  for (learning::HeadSpec& head : architecture.heads)
    head.sizes.back() = architecture.latent_size();
  learning::PerceptionNet<float> net(architecture, config.seed);
  net.encoder.standardisation =
      learning::Standardisation<float>::fit(train, config.perTapStandardisation);
  learning::SpatialEncoder<float> emaTarget = net.encoder;
  learning::Adam<float> adam({{net.parameters(), config.learningRate, config.weightDecay}});
  learning::Rng rng(config.seed ^ 0xD1B54A32D192ED03ULL);  // data order; init uses `seed` itself
  BatchSchedule schedule(0, trainFrames - span, config.batchSize / config.chunks, config.chunks);
  const std::uint64_t dataHash = fingerprint(series);
  int step = 0;

  if (options.resume) {
    const json& data = checkpoint.at("data");
    if (data.at("samples").get<int>() != frames ||
        data.at("fingerprint").get<std::uint64_t>() != dataHash)
      throw TrainingError(options.data + ": not the data set the checkpoint was trained on (" +
                          checkpointUsed + " was made from " + data.at("path").get<std::string>() +
                          ")");
    learning::load_net_json(checkpoint.at("net"), net, checkpointUsed);
    adam.state_from_json(checkpoint.at("adam"));
    learning::rng_from_json(checkpoint.at("rng"), rng);
    schedule.fromJson(checkpoint.at("schedule"));
    step = checkpoint.at("step").get<int>();
    if (mode == learning::TargetMode::kEma) {
      learning::load_state_dict(checkpoint.at("ema"), emaTarget.parameters(), checkpointUsed);
      emaTarget.standardisation = net.encoder.standardisation;
    }
    run.cutLog("loss.jsonl", [&](const json& line) { return line.value("step", 0) <= step; });
    run.recordResume(
        {{"step", step},
         {"checkpoint", checkpointUsed},
         {"commandLine", options.commandLine},
         {"manifest", makeManifest(json::object(), std::nullopt, options.commandLine)}});
    progress << "pretrain: resuming " << options.out << " at step " << step << " from "
             << checkpointUsed << "\n";
  } else {
    fs::remove(lossPath);
    json manifest = makeManifest(config.toJson(), config.seed, options.commandLine);
    manifest["stage"] = "pretrain";
    manifest["data"] = {{"path", options.data},
                        {"samples", frames},
                        {"trainFrames", trainFrames},
                        {"validationFrames", validationFrames},
                        {"sampleInterval", series.sampleInterval},
                        {"fingerprint", dataHash},
                        {"manifest", series.manifest}};
    run.writeManifest(manifest);
  }

  progress << "pretrain: " << options.data << ": " << trainFrames << " training frames, "
           << validationFrames << " validation frames (" << validationStarts.size()
           << " windows scored), window " << config.window << ", horizon " << config.horizon
           << ", batch " << config.batchSize << " (" << config.chunks << " runs of "
           << config.batchSize / config.chunks << "), " << schedule.batchesPerEpoch()
           << " batches per epoch, target " << config.target << "\n";

  const auto saveCheckpoint = [&]() {
    json ck = {{"format", kCheckpointFormat},
               {"step", step},
               {"config", config.toJson()},
               {"data", {{"path", options.data}, {"samples", frames}, {"fingerprint", dataHash}}},
               {"net", learning::net_to_json(net)},
               {"adam", adam.state_to_json()},
               {"rng", learning::rng_to_json(rng)},
               {"schedule", schedule.toJson()}};
    if (mode == learning::TargetMode::kEma)
      ck["ema"] = learning::state_dict_to_json(emaTarget.parameters(), json::object());
    run.writeCheckpoint(ck);
  };

  PretrainResult result;
  double validationSeconds = 0;
  const auto addValidation = [&](json& line) {
    if (validationStarts.empty()) {
      line["val_loss"] = nullptr;
      return;
    }
    const Stopwatch validationClock;
    const learning::PretrainStats v =
        evaluate(net, validation, validationStarts, config.window, config.horizon, mode,
                 mode == learning::TargetMode::kEma ? &emaTarget : nullptr);
    line["val_loss"] = v.loss;
    line["val_cos1"] = v.cosine1;
    line["val_cos2"] = v.cosine2;
    line["val_collapse"] = v.collapse;
    // The persistence forecast z_{t+k} = z_t under the same encoder: a task it nearly solves
    // needs no dynamics (docs/pretrain-perceive.md).
    line["val_persistence_cos1"] = v.persistence1;
    line["val_persistence_cos2"] = v.persistence2;
    result.validationLoss = v.loss;
    result.validation = v;
    validationSeconds += validationClock.seconds();
  };
  if (step == 0) {  // the untrained network: where the curves start
    json line = {{"step", 0},
                 {"epoch", 0},
                 {"train_loss", nullptr},
                 {"train_cos1", nullptr},
                 {"train_cos2", nullptr},
                 {"collapse", nullptr},
                 {"grad_norm", nullptr},
                 {"lr", learningRateAt(config, 0)}};
    addValidation(line);
    appendJsonLine(lossPath, line);
  }
  Accumulator acc;
  const learning::NamedParameters<float> params = net.parameters();
  const int startStep = step;
  const Stopwatch loopClock;
  while (step < config.steps) {
    const double lr = learningRateAt(config, step);
    adam.set_lr(0, lr);
    const auto batch = learning::make_window_batch(train, schedule.next(rng), config.window,
                                                   kFuture, true, config.horizon);
    adam.zero_grad();
    const learning::PretrainStats s = learning::pretrain_forward_backward(
        net, batch, mode, mode == learning::TargetMode::kEma ? &emaTarget : nullptr);
    if (!std::isfinite(s.loss))
      throw TrainingError("pretrain: the loss is not finite at step " + std::to_string(step + 1) +
                          " (lower learningRate?)");
    const double gradNorm =
        learning::clip_grad_norm(params, config.gradClip > 0 ? config.gradClip : kInf);
    adam.step();
    if (mode == learning::TargetMode::kEma)
      learning::ema_update(emaTarget, net.encoder, config.emaDecay);
    ++step;
    acc.add(s, gradNorm);

    if (step % config.logEvery == 0 || step == config.steps) {
      const double n = acc.n;
      json line = {{"step", step},
                   {"epoch", schedule.epoch()},
                   {"train_loss", acc.loss / n},
                   {"train_cos1", acc.cos1 / n},
                   {"train_cos2", acc.cos2 / n},
                   {"collapse", acc.collapse / n},
                   {"grad_norm", acc.gradNorm / n},
                   {"lr", lr}};
      result.trainLoss = acc.loss / n;
      result.collapse = acc.collapse / n;
      addValidation(line);
      appendJsonLine(lossPath, line);
      acc = Accumulator{};
      const double elapsed = loopClock.seconds();
      const double rate = double(step - startStep) / std::max(elapsed, 1e-9);
      std::ostringstream text;
      text.precision(4);
      text << "pretrain: step " << step << "/" << config.steps << " epoch " << schedule.epoch()
           << " train " << line["train_loss"].get<double>();
      if (!validationStarts.empty()) text << " val " << line["val_loss"].get<double>();
      text << " collapse " << line["collapse"].get<double>() << " lr " << lr << " | " << rate
           << " steps/s, " << formatDuration(elapsed) << " elapsed, ETA "
           << formatDuration(double(config.steps - step) / rate) << "\n";
      progress << text.str() << std::flush;
      if (step % config.checkpointEvery == 0 || step == config.steps) saveCheckpoint();
    }
    if (options.stopAfterStep >= 0 && step >= options.stopAfterStep && step < config.steps) {
      result.steps = step;
      result.wallSeconds = wall.seconds();
      return result;  // as if killed: no final files
    }
  }

  learning::save_weights(file("encoder.json"), net);
  result.steps = step;
  result.finished = true;
  result.wallSeconds = wall.seconds();
  result.stepsPerSecond = double(step - startStep) / std::max(loopClock.seconds(), 1e-9);
  const json summary = {
      {"steps", step},
      {"trainLoss", result.trainLoss},
      {"validationLoss", validationStarts.empty() ? json(nullptr) : json(result.validationLoss)},
      {"validationCosines",
       validationStarts.empty()
           ? json(nullptr)
           : json{{"learned", {result.validation.cosine1, result.validation.cosine2}},
                  {"persistence",
                   {result.validation.persistence1, result.validation.persistence2}}}},
      {"collapse", result.collapse},
      {"wallSeconds", result.wallSeconds},
      {"stepsThisRun", step - startStep},
      {"stepsPerSecond", result.stepsPerSecond},
      {"windowsPerSecond", result.stepsPerSecond * config.batchSize},
      {"validationSeconds", validationSeconds},
      {"threads", config.threads}};
  writeJsonAtomically(file("summary.json"), summary);
  if (options.plot) {
    const std::string problem = runPlotScript("plot_pretrain.py", {lossPath, file("loss.png")});
    if (!problem.empty()) progress << "pretrain: warning: no loss.png (" << problem << ")\n";
  }
  if (!validationStarts.empty())
    progress << "pretrain: validation cosines t+" << config.horizon << ", t+" << 2 * config.horizon
             << ": learned " << result.validation.cosine1 << ", " << result.validation.cosine2
             << "; persistence (z_t) " << result.validation.persistence1 << ", "
             << result.validation.persistence2 << "\n";
  progress << "pretrain: wrote " << file("encoder.json") << " after " << step << " steps in "
           << formatDuration(result.wallSeconds) << " (" << result.stepsPerSecond << " steps/s)\n";
  return result;
}

}  // namespace perceptfoam
