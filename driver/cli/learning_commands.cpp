// The learning stages' subcommands: pretrain, perceive, sensitivity, infer.
#include <iostream>
#include <memory>

#include "driver/cli/commands.hpp"
#include "driver/core/run_lock.hpp"
#include "driver/stages/infer.hpp"
#include "driver/stages/perceive.hpp"
#include "driver/stages/pretrain.hpp"
#include "driver/stages/sensitivity.hpp"
#include "learning/state_dict.h"

namespace perceptfoam {

void addPretrainCommand(CLI::App& app, const CommandLine& commandLine) {
  struct Options {
    PretrainOptions run;
    bool helpConfig = false, noPlot = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* command = app.add_subcommand(
      "pretrain",
      "Self-supervised pretraining of the perception network (docs/paper.md section 4), resumable");
  command->add_option("--data", options->run.data, "Training data set (e.g. DIR/train.h5)");
  command->add_option("--out", options->run.out, "Run folder (encoder.json, loss.jsonl, ...)");
  command
      ->add_option("--config", options->run.configPath,
                   "JSON config (every field optional; see --help-config)")
      ->check(CLI::ExistingFile);
  command->add_flag("--resume", options->run.resume,
                    "Continue from RUN/checkpoint.json (same results as an uninterrupted run)");
  command->add_flag("--no-plot", options->noPlot, "Do not make loss.png");
  command->add_option("--stop-after-step", options->run.stopAfterStep,
                      "Testing aid: stop after this step as if killed");
  command->add_flag("--help-config", options->helpConfig,
                    "Print every config field with its default and allowed range");
  command->callback([options, commandLine]() {
    if (options->helpConfig) {
      std::cout << pretrainConfigSchema().helpText();
      return;
    }
    if (options->run.data.empty()) throw std::runtime_error("pretrain: --data FILE is required");
    if (options->run.out.empty()) throw std::runtime_error("pretrain: --out RUN is required");
    options->run.commandLine = commandLine;
    options->run.plot = !options->noPlot;
    runPretrain(options->run);  // its RunFolder holds RUN's lock: one pretrain per folder
  });
}

void addPerceiveCommand(CLI::App& app, const CommandLine& commandLine) {
  struct Options {
    PerceiveOptions run;
    std::vector<std::string> pretrained;
    int seeds = 0;
    bool helpConfig = false, noPlot = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* command = app.add_subcommand("perceive",
                                         "Obstacle perception (docs/paper.md section 5): "
                                         "pretrained vs baseline agents on the test sets, "
                                         "resumable");
  command->add_option("--train", options->run.train, "Labelled training data set (DIR/train.h5)");
  command->add_option("--test", options->run.tests, "Test data sets (DIR/test1.h5 ...)")
      ->expected(1, -1);
  command
      ->add_option("--pretrained", options->pretrained,
                   "Weights file of `driver pretrain` (RUN/encoder.json), or NAME=FILE for an "
                   "agent named NAME (several: one agent each); without any only the baseline "
                   "is trained")
      ->expected(1, -1);
  command->add_option("--out", options->run.out, "Run folder (log.jsonl, summary.json, PNGs)");
  command
      ->add_option("--config", options->run.configPath,
                   "JSON config (every field optional; see --help-config)")
      ->check(CLI::ExistingFile);
  command->add_option("--seeds", options->seeds, "Seeds per agent (overrides the config)")
      ->check(CLI::Range(1, 1000));
  command->add_flag("--no-plot", options->noPlot, "Do not make the PNG figures");
  command->add_flag("--resume", options->run.resume,
                    "Continue from RUN/checkpoint.json (same results as an uninterrupted run)");
  command->add_option("--stop-after-step", options->run.stopAfterStep,
                      "Testing aid: stop after this step (seed k's step s counts k * steps + s) "
                      "as if killed");
  command->add_flag("--help-config", options->helpConfig,
                    "Print every config field with its default and allowed range");
  command->callback([options, commandLine]() {
    if (options->helpConfig) {
      std::cout << perceiveConfigSchema().helpText();
      return;
    }
    if (options->run.train.empty()) throw std::runtime_error("perceive: --train FILE is required");
    if (options->run.tests.empty())
      throw std::runtime_error("perceive: --test FILE... is required");
    if (options->run.out.empty()) throw std::runtime_error("perceive: --out RUN is required");
    if (options->seeds > 0) options->run.seeds = options->seeds;
    options->run.pretrained = parsePretrainedAgents(options->pretrained);
    options->run.commandLine = commandLine;
    options->run.plot = !options->noPlot;
    runPerceive(options->run);  // its RunFolder holds RUN's lock: one perceive per folder
  });
}

void addInferCommand(CLI::App& app, const CommandLine& commandLine) {
  auto options = std::make_shared<InferOptions>();
  CLI::App* command = app.add_subcommand(
      "infer",
      "Run a weights file over a data set: h and every head's output per window, z per frame, "
      "into an HDF5 file (docs/formats.md)");
  command->add_option("--weights", options->weights,
                      "Weights file of pretrain, perceive or rl (PyTorch state_dict JSON)");
  command->add_option("--data", options->data, "Data set (.h5) of the same tap count");
  command->add_option("--out", options->out, "Output file (.h5)");
  command->add_option("--window", options->window, "Frames per window (default 100)")
      ->check(CLI::Range(1, 100000));
  command->add_option("--stride", options->stride, "Frames between window starts (default 1)")
      ->check(CLI::Range(1, 100000));
  command->add_flag("!--no-latents", options->latents, "Leave out z of every frame");
  command->callback([options, commandLine]() {
    options->commandLine = commandLine;
    const InferResult r = runInfer(*options);
    std::cout << "infer: " << r.windows << " windows of " << options->window << " frames, "
              << r.frames << " frames, heads";
    for (const std::string& h : r.heads) std::cout << " " << h;
    std::cout << " -> " << options->out << "\n";
  });
}

void addRestampWeightsCommand(CLI::App& app) {
  auto file = std::make_shared<std::string>();
  CLI::App* command = app.add_subcommand(
      "restamp-weights",
      "Accept an edited weights file: check that it loads as the network its meta describes, "
      "then write a fresh meta.checksum into it");
  command->add_option("FILE", *file, "Weights file (PyTorch state_dict JSON)")
      ->required()
      ->check(CLI::ExistingFile);
  command->callback([file]() {
    std::cout << "restamp-weights: " << *file << ": checksum " << learning::restamp_weights(*file)
              << "\n";
  });
}

void addSensitivityCommand(CLI::App& app, const CommandLine& commandLine) {
  struct Options {
    SensitivityOptions run;
    std::vector<std::string> models;
    bool noPlot = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* command = app.add_subcommand(
      "sensitivity",
      "Sensitivity of h_t to each pressure tap (docs/paper.md section 7): CSV, JSON, heat-map PNG");
  command
      ->add_option("--model", options->models,
                   "LABEL=FILE (weights of pretrain/perceive/rl) or LABEL=random:SEED")
      ->expected(1, -1)
      ->required();
  command->add_option("--data", options->run.data, "Data set (e.g. DIR/test1.h5)")->required();
  command->add_option("--out", options->run.out, "Output folder")->required();
  command->add_option("--window", options->run.window, "Frames per window (default 100)");
  command->add_option("--windows", options->run.windows,
                      "Windows, evenly spaced over the set (default 200)");
  command->add_flag("--no-plot", options->noPlot, "Do not make sensitivity.png");
  command->callback([options, commandLine]() {
    for (const std::string& m : options->models)
      options->run.models.push_back(parseSensitivityModel(m));
    options->run.commandLine = commandLine;
    options->run.plot = !options->noPlot;
    const RunLock lock(options->run.out, commandLine);  // one sensitivity per output folder
    runSensitivity(options->run);
  });
}

}  // namespace perceptfoam
