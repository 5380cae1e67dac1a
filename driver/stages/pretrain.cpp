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
  std::vector<std::string> free = {"threads"};
  if (saved.lrSchedule == "constant") free.push_back("steps");
  requireCheckpointConfig(saved.toJson(), config.toJson(), free, options.configPath,
                          checkpointUsed);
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

namespace {

// The net whose encoder standardises the training split's frames: its architecture from the data
// (the tap count), the pretraining heads predicting z (50 long for 200 taps).
learning::PerceptionNet<float> makeNet(const PretrainSplit& split, const PretrainConfig& config) {
  learning::PerceptionConfig architecture;
  architecture.taps = int(split.series.p.rows());
  for (learning::HeadSpec& head : architecture.heads)
    head.sizes.back() = architecture.latent_size();
  learning::PerceptionNet<float> net(architecture, config.seed);
  net.encoder.standardisation =
      learning::Standardisation<float>::fit(split.train, config.perTapStandardisation);
  return net;
}

// The learning module's thread count, set before anything is computed (results do not depend on
// it).
PretrainConfig withThreads(PretrainConfig config) {
  learning::set_num_threads(config.threads);
  return config;
}

const std::string& requireOut(const PretrainOptions& options) {
  if (options.out.empty()) throw TrainingError("pretrain: --out RUN is required");
  fs::create_directories(options.out);
  return options.out;
}

// One pretraining run: the model, its optimiser and data order (fresh or from the checkpoint),
// and the loop that trains, validates, logs and checkpoints them. The run folder (RunFolder) owns
// the files: manifest, checkpoints, loss.jsonl cut back on resume.
class PretrainRun {
 public:
  explicit PretrainRun(const PretrainOptions& options)
      : o_(options),
        progress_(options.progress ? *options.progress : std::cerr),
        run_(requireOut(options), "pretrain", kCheckpointFormat, options.commandLine, &progress_),
        lossPath_(run_.file("loss.jsonl")),
        config_(withThreads(resolveConfig(options, run_, progress_, checkpoint_, checkpointUsed_))),
        split_(splitInTime(options.data, config_)),
        mode_(learning::target_mode_from_string(config_.target)),
        net_(makeNet(split_, config_)),
        emaTarget_(net_.encoder),
        adam_({{net_.parameters(), config_.learningRate, config_.weightDecay}}),
        rng_(config_.seed ^ 0xD1B54A32D192ED03ULL),  // data order; init uses `seed` itself
        schedule_(0, split_.trainFrames - split_.span, config_.batchSize / config_.chunks,
                  config_.chunks),
        dataHash_(fingerprint(split_.series)) {
    if (o_.resume)
      resume();
    else
      start();
    progress_ << "pretrain: " << o_.data << ": " << split_.trainFrames << " training frames, "
              << split_.validationFrames << " validation frames (" << split_.validationStarts.size()
              << " windows scored), window " << config_.window << ", horizon " << config_.horizon
              << ", batch " << config_.batchSize << " (" << config_.chunks << " runs of "
              << config_.batchSize / config_.chunks << "), " << schedule_.batchesPerEpoch()
              << " batches per epoch, target " << config_.target << "\n";
  }

  // Trains to config.steps (or options.stopAfterStep, as if killed: no final files).
  PretrainResult train() {
    if (step_ == 0) logUntrained();
    Accumulator acc;
    const learning::NamedParameters<float> params = net_.parameters();
    const int startStep = step_;
    const Stopwatch loopClock;
    while (step_ < config_.steps) {
      const double lr = learningRateAt(config_, step_);
      adam_.set_lr(0, lr);
      const auto batch = learning::make_window_batch(
          split_.train, schedule_.next(rng_), config_.window, kFuture, true, config_.horizon);
      adam_.zero_grad();
      const learning::PretrainStats s =
          learning::pretrain_forward_backward(net_, batch, mode_, emaOrNull());
      if (!std::isfinite(s.loss))
        throw TrainingError("pretrain: the loss is not finite at step " +
                            std::to_string(step_ + 1) + " (lower learningRate?)");
      const double gradNorm =
          learning::clip_grad_norm(params, config_.gradClip > 0 ? config_.gradClip : kInf);
      adam_.step();
      if (mode_ == learning::TargetMode::kEma)
        learning::ema_update(emaTarget_, net_.encoder, config_.emaDecay);
      ++step_;
      acc.add(s, gradNorm);

      if (step_ % config_.logEvery == 0 || step_ == config_.steps) {
        logStep(acc, lr, double(step_ - startStep) / std::max(loopClock.seconds(), 1e-9),
                loopClock.seconds());
        acc = Accumulator{};
        if (step_ % config_.checkpointEvery == 0 || step_ == config_.steps) saveCheckpoint();
      }
      if (o_.stopAfterStep >= 0 && step_ >= o_.stopAfterStep && step_ < config_.steps) {
        result_.steps = step_;
        result_.wallSeconds = wall_.seconds();
        return result_;
      }
    }
    result_.stepsPerSecond = double(step_ - startStep) / std::max(loopClock.seconds(), 1e-9);
    finish(startStep);
    return result_;
  }

 private:
  const learning::SpatialEncoder<float>* emaOrNull() const {
    return mode_ == learning::TargetMode::kEma ? &emaTarget_ : nullptr;
  }

  void resume() {
    const json& data = checkpoint_.at("data");
    if (data.at("samples").get<int>() != split_.series.frames() ||
        data.at("fingerprint").get<std::uint64_t>() != dataHash_)
      throw TrainingError(o_.data + ": not the data set the checkpoint was trained on (" +
                          checkpointUsed_ + " was made from " + data.at("path").get<std::string>() +
                          ")");
    learning::load_net_json(checkpoint_.at("net"), net_, checkpointUsed_);
    adam_.state_from_json(checkpoint_.at("adam"));
    learning::rng_from_json(checkpoint_.at("rng"), rng_);
    schedule_.fromJson(checkpoint_.at("schedule"));
    step_ = checkpoint_.at("step").get<int>();
    if (mode_ == learning::TargetMode::kEma) {
      learning::load_state_dict(checkpoint_.at("ema"), emaTarget_.parameters(), checkpointUsed_);
      emaTarget_.standardisation = net_.encoder.standardisation;
    }
    run_.cutLog("loss.jsonl", [&](const json& line) { return line.value("step", 0) <= step_; });
    run_.recordResume({{"step", step_},
                       {"checkpoint", checkpointUsed_},
                       {"commandLine", o_.commandLine},
                       {"manifest", makeManifest(json::object(), std::nullopt, o_.commandLine)}});
    progress_ << "pretrain: resuming " << o_.out << " at step " << step_ << " from "
              << checkpointUsed_ << "\n";
  }

  void start() {
    fs::remove(lossPath_);
    json manifest = makeManifest(config_.toJson(), config_.seed, o_.commandLine);
    manifest["stage"] = "pretrain";
    manifest["data"] = {{"path", o_.data},
                        {"samples", split_.series.frames()},
                        {"trainFrames", split_.trainFrames},
                        {"validationFrames", split_.validationFrames},
                        {"sampleInterval", split_.series.sampleInterval},
                        {"fingerprint", dataHash_},
                        {"manifest", split_.series.manifest}};
    run_.writeManifest(manifest);
  }

  void saveCheckpoint() {
    json ck = {
        {"format", kCheckpointFormat},
        {"step", step_},
        {"config", config_.toJson()},
        {"data",
         {{"path", o_.data}, {"samples", split_.series.frames()}, {"fingerprint", dataHash_}}},
        {"net", learning::net_to_json(net_)},
        {"adam", adam_.state_to_json()},
        {"rng", learning::rng_to_json(rng_)},
        {"schedule", schedule_.toJson()}};
    if (mode_ == learning::TargetMode::kEma)
      ck["ema"] = learning::state_dict_to_json(emaTarget_.parameters(), json::object());
    run_.writeCheckpoint(ck);
  }

  // The validation split's scores into `line` (null without a validation split).
  void addValidation(json& line) {
    if (split_.validationStarts.empty()) {
      line["val_loss"] = nullptr;
      return;
    }
    const Stopwatch validationClock;
    const learning::PretrainStats v = evaluate(net_, split_.validation, split_.validationStarts,
                                               config_.window, config_.horizon, mode_, emaOrNull());
    line["val_loss"] = v.loss;
    line["val_cos1"] = v.cosine1;
    line["val_cos2"] = v.cosine2;
    line["val_collapse"] = v.collapse;
    // The persistence forecast z_{t+k} = z_t under the same encoder: a task it nearly solves
    // needs no dynamics (docs/pretrain-perceive.md).
    line["val_persistence_cos1"] = v.persistence1;
    line["val_persistence_cos2"] = v.persistence2;
    result_.validationLoss = v.loss;
    result_.validation = v;
    validationSeconds_ += validationClock.seconds();
  }

  void logUntrained() {  // where the curves start
    json line = {{"step", 0},
                 {"epoch", 0},
                 {"train_loss", nullptr},
                 {"train_cos1", nullptr},
                 {"train_cos2", nullptr},
                 {"collapse", nullptr},
                 {"grad_norm", nullptr},
                 {"lr", learningRateAt(config_, 0)}};
    addValidation(line);
    appendJsonLine(lossPath_, line);
  }

  void logStep(const Accumulator& acc, double lr, double rate, double elapsed) {
    const double n = acc.n;
    json line = {{"step", step_},
                 {"epoch", schedule_.epoch()},
                 {"train_loss", acc.loss / n},
                 {"train_cos1", acc.cos1 / n},
                 {"train_cos2", acc.cos2 / n},
                 {"collapse", acc.collapse / n},
                 {"grad_norm", acc.gradNorm / n},
                 {"lr", lr}};
    result_.trainLoss = acc.loss / n;
    result_.collapse = acc.collapse / n;
    addValidation(line);
    appendJsonLine(lossPath_, line);
    std::ostringstream text;
    text.precision(4);
    text << "pretrain: step " << step_ << "/" << config_.steps << " epoch " << schedule_.epoch()
         << " train " << line["train_loss"].get<double>();
    if (!split_.validationStarts.empty()) text << " val " << line["val_loss"].get<double>();
    text << " collapse " << line["collapse"].get<double>() << " lr " << lr << " | " << rate
         << " steps/s, " << formatDuration(elapsed) << " elapsed, ETA "
         << formatDuration(double(config_.steps - step_) / rate) << "\n";
    progress_ << text.str() << std::flush;
  }

  // encoder.json, summary.json, loss.png.
  void finish(int startStep) {
    const std::string encoderPath = run_.file("encoder.json");
    learning::save_weights(encoderPath, net_);
    result_.steps = step_;
    result_.finished = true;
    result_.wallSeconds = wall_.seconds();
    const bool validated = !split_.validationStarts.empty();
    const learning::PretrainStats& v = result_.validation;
    const json summary = {
        {"steps", step_},
        {"trainLoss", result_.trainLoss},
        {"validationLoss", validated ? json(result_.validationLoss) : json(nullptr)},
        {"validationCosines", validated ? json{{"learned", {v.cosine1, v.cosine2}},
                                               {"persistence", {v.persistence1, v.persistence2}}}
                                        : json(nullptr)},
        {"collapse", result_.collapse},
        {"wallSeconds", result_.wallSeconds},
        {"stepsThisRun", step_ - startStep},
        {"stepsPerSecond", result_.stepsPerSecond},
        {"windowsPerSecond", result_.stepsPerSecond * config_.batchSize},
        {"validationSeconds", validationSeconds_},
        {"threads", config_.threads}};
    writeJsonAtomically(run_.file("summary.json"), summary);
    if (o_.plot) {
      const std::string problem =
          runPlotScript("plot_pretrain.py", {lossPath_, run_.file("loss.png")});
      if (!problem.empty()) progress_ << "pretrain: warning: no loss.png (" << problem << ")\n";
    }
    if (validated)
      progress_ << "pretrain: validation cosines t+" << config_.horizon << ", t+"
                << 2 * config_.horizon << ": learned " << v.cosine1 << ", " << v.cosine2
                << "; persistence (z_t) " << v.persistence1 << ", " << v.persistence2 << "\n";
    progress_ << "pretrain: wrote " << encoderPath << " after " << step_ << " steps in "
              << formatDuration(result_.wallSeconds) << " (" << result_.stepsPerSecond
              << " steps/s)\n";
  }

  const PretrainOptions& o_;
  std::ostream& progress_;
  const Stopwatch wall_;
  const RunFolder run_;
  const std::string lossPath_;
  json checkpoint_;             // read by resolveConfig on --resume
  std::string checkpointUsed_;  // the file it came from (checkpoint.json or .prev)
  const PretrainConfig config_;
  const PretrainSplit split_;
  const learning::TargetMode mode_;
  learning::PerceptionNet<float> net_;
  learning::SpatialEncoder<float> emaTarget_;  // the EMA target encoder (target "ema")
  learning::Adam<float> adam_;
  learning::Rng rng_;
  BatchSchedule schedule_;
  const std::uint64_t dataHash_;
  int step_ = 0;
  PretrainResult result_;
  double validationSeconds_ = 0;
};

}  // namespace

PretrainResult runPretrain(const PretrainOptions& options) { return PretrainRun(options).train(); }

}  // namespace perceptfoam
