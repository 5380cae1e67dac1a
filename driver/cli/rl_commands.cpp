// `driver rl`: PPO drag reduction (docs/paper.md section 6); see rl.hpp.
#include <iostream>
#include <memory>

#include "driver/cli/commands.hpp"
#include "driver/stages/rl.hpp"

namespace perceptfoam {

void addRlCommand(CLI::App& app, const CommandLine& commandLine) {
  struct Options {
    RlOptions run;
    bool helpConfig = false, noPlot = false;
    std::string executor = "local";
  };
  auto options = std::make_shared<Options>();
  CLI::App* command = app.add_subcommand(
      "rl",
      "Drag reduction by PPO: pretrained / baseline agents, random / stationary references, "
      "resumable");
  command->add_option("--out", options->run.out, "Output folder (one sub-folder per run)");
  command->add_option(
      "--preset", options->run.preset,
      "reduced (default), paper (paperCoarse mesh), paperSmall (the paper's numbers on the small "
      "mesh: the campaign), tiny (CI)");
  command
      ->add_option("--config", options->run.configPath,
                   "JSON overriding the preset's fields (see --help-config)")
      ->check(CLI::ExistingFile);
  command
      ->add_option("--encoder", options->run.encoders,
                   "pretrained, baseline, or the references random (uniform random actions), "
                   "stationary (held on the centreline), static, periodic, phaseLocked, follower, "
                   "perceptionFollower (their settings: the config's `reference`); default "
                   "pretrained")
      ->expected(1, -1);
  command->add_option("--weights", options->run.weights,
                      "Encoder weights of `driver pretrain` (RUN/encoder.json)");
  command->add_option("--episodes", options->run.episodes, "Episodes per run (overrides config)")
      ->check(CLI::Range(1, 100000));
  command->add_option("--seed", options->run.seed, "First seed (overrides config)");
  command->add_option("--repeats", options->run.repeats, "Runs per encoder, seeds seed, seed+1, ..")
      ->check(CLI::Range(1, 1000));
  command->add_option("--run-name", options->run.runName,
                      "The run's folder OUT/NAME instead of OUT/ENCODER-seedS (one encoder): "
                      "settings of a reference side by side over one developed flow");
  command
      ->add_option("--envs", options->run.envs,
                   "Environments side by side per run (one serial solver per core); their "
                   "episodes are merged into one update")
      ->check(CLI::Range(1, 64));
  command->add_flag("--resume", options->run.resume, "Continue runs from their checkpoints");
  command->add_option("--environment", options->run.environment,
                      "openfoam (default) or synthetic (a cheap drag landscape for checks)");
  command
      ->add_option("--stall-timeout", options->run.stallTimeout,
                   "Wall seconds without a new sample before a solver counts as hung")
      ->check(CLI::PositiveNumber);
  command->add_option("--executor", options->executor,
                      "Where the solvers run: local (default), slurm (one job per environment), "
                      "or a JSON file of an executor section (docs/cluster.md)");
  command->add_option("--stop-after-episode", options->run.stopAfterEpisode,
                      "Testing aid: stop after this episode as if killed");
  command->add_flag("--no-plot", options->noPlot, "Do not make the figures");
  command->add_flag("--help-config", options->helpConfig,
                    "Print every config field with its default under --preset and allowed range");
  // `driver rl evaluate`: a trained policy's mean action, no noise, scored and logged like
  // training, from OUT's developed flow or from where a run ended (--from RUN).
  struct EvaluateOptions {
    RlOptions run;
    bool noPlot = false;
  };
  auto evaluation = std::make_shared<EvaluateOptions>();
  CLI::App* evaluate = command->add_subcommand(
      "evaluate",
      "Deterministic evaluation: a trained policy (a run's policy.json) by its mean action, no "
      "noise, logged like training into OUT/evaluate-<run> (or --run-name)");
  evaluate->add_option("--weights", evaluation->run.weights, "The policy: RUN/policy.json")
      ->required()
      ->check(CLI::ExistingFile);
  evaluate->add_option("--episodes", evaluation->run.episodes, "Episodes to evaluate")
      ->required()
      ->check(CLI::Range(1, 100000));
  evaluate->add_option("--out", evaluation->run.out, "Output folder")->required();
  evaluate
      ->add_option("--from", evaluation->run.fromRun,
                   "Start where this run (RUN folder) ended, its last checkpointed state; "
                   "default: OUT/developed, made like driver rl's")
      ->check(CLI::ExistingDirectory);
  evaluate->add_option("--preset", evaluation->run.preset,
                       "The task's preset (the trained run's), default reduced");
  evaluate
      ->add_option("--config", evaluation->run.configPath,
                   "JSON overriding the preset's fields (the trained run's config)")
      ->check(CLI::ExistingFile);
  evaluate->add_option("--run-name", evaluation->run.runName, "The folder OUT/NAME");
  evaluate->add_option("--environment", evaluation->run.environment, "openfoam or synthetic");
  evaluate->add_option("--stall-timeout", evaluation->run.stallTimeout,
                       "Wall seconds without a new sample before a solver counts as hung");
  evaluate->add_flag("--resume", evaluation->run.resume, "Continue from its checkpoint");
  evaluate->add_flag("--no-plot", evaluation->noPlot, "Do not make the figures");
  evaluate->callback([evaluation, commandLine]() {
    evaluation->run.encoders = {"evaluate"};
    evaluation->run.commandLine = commandLine;
    evaluation->run.plot = !evaluation->noPlot;
    runRl(evaluation->run);
  });

  command->callback([options, command, evaluate, commandLine]() {
    if (evaluate->parsed()) return;  // `driver rl evaluate` ran
    if (options->helpConfig) {
      // The defaults shown are the preset's (--preset), so a user sees what it sets.
      const RlConfig defaults = rlPreset(options->run.preset);
      std::cout << "Config fields of driver rl, with the defaults of --preset "
                << options->run.preset << ":\n"
                << rlConfigSchema().helpText(defaults);
      return;
    }
    options->run.seedGiven = command->count("--seed") > 0;
    options->run.commandLine = commandLine;
    options->run.plot = !options->noPlot;
    options->run.executor = executorFromOption(options->executor);
    runRl(options->run);
  });
}

}  // namespace perceptfoam
