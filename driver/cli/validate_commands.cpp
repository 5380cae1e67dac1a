// The solver validation subcommands: validate (docs/paper.md section 8, see validation.hpp) and
// wake-stats (the same estimators on one case folder, finished or still running).
#include <cstdio>
#include <iostream>
#include <memory>

#include "driver/cli/commands.hpp"
#include "driver/core/run_lock.hpp"
#include "driver/stages/validation.hpp"

namespace perceptfoam {

void addValidateCommand(CLI::App& app, const CommandLine& commandLine) {
  struct Options {
    ValidationOptions validation;
    double transient = -1;
    double oscillationFrequency = -1;
    double maxCourant = -1;
    double restartInterval = -1;
    std::string ddtScheme;
    bool noPlots = false;
    std::string executor = "local";
  };
  auto options = std::make_shared<Options>();
  ValidationOptions& v = options->validation;
  v.cases = {"all"};
  CLI::App* command =
      app.add_subcommand("validate",
                         "Solver validation suite (docs/paper.md section 8): single cylinder at Re "
                         "80/100/150, in-line "
                         "oscillating cylinder, mesh convergence; table + figures, resumable");
  command->add_option("--out", v.outDir, "Folder of the case folders, table and figures")
      ->required();
  command
      ->add_option("--cases", v.cases,
                   "cylinder80 cylinder100 cylinder150 oscillating convergence, or all")
      ->delimiter(',')
      ->expected(1, -1);
  command->add_option("--preset", v.preset, "Mesh preset (small, medium, paperCoarse, paperFine)");
  command
      ->add_option("--convergence-presets", v.convergencePresets,
                   "The two presets of the convergence case, coarse,fine (default: --preset and "
                   "the next finer one)")
      ->delimiter(',')
      ->expected(2);
  command->add_option("--duration", v.duration, "Simulated time units of each case")
      ->check(CLI::PositiveNumber);
  command
      ->add_option("--transient", options->transient,
                   "Start-up time discarded before averaging (default: duration / 2)")
      ->check(CLI::NonNegativeNumber);
  command
      ->add_option("--oscillation-frequency", options->oscillationFrequency,
                   "Frequency of the in-line oscillation (default: twice cylinder100's measured "
                   "shedding frequency)")
      ->check(CLI::PositiveNumber);
  CLI::Option* maxCourant = command->add_option(
      "--max-courant", options->maxCourant,
      "Courant limit of every case's time step, for a time-step study, in (0, 1] (default: the "
      "config's 0.5; the table's dt column shows the step it gives)");
  command->add_option("--ddt-scheme", options->ddtScheme,
                      "Time scheme of every case: Euler (default, first order) or backward "
                      "(second order)");
  command
      ->add_option("--restart-interval", options->restartInterval,
                   "Time units between a new case's restart (write) times; must divide "
                   "--duration (default: min(10, duration); an existing case keeps its own)")
      ->check(CLI::PositiveNumber);
  command->add_option("--jobs", v.jobs, "Cases run side by side (one serial solver per core)")
      ->check(CLI::Range(1, 64));
  command
      ->add_option("--stall-timeout", v.stallTimeout,
                   "Wall seconds without a new sample before a solver counts as hung")
      ->check(CLI::PositiveNumber);
  command->add_option("--executor", options->executor,
                      "Where the solvers run: local (default), slurm (one job per case), or a "
                      "JSON file of an executor section (docs/cluster.md)");
  command->add_flag("--no-plots", options->noPlots, "Skip tools/plot_validation.py");
  command->callback([options, commandLine, maxCourant]() {
    ValidationOptions run = options->validation;
    if (options->transient >= 0) run.transient = options->transient;
    if (options->oscillationFrequency > 0) run.oscillationFrequency = options->oscillationFrequency;
    if (maxCourant->count() > 0) run.maxCourant = options->maxCourant;  // range: runValidation
    if (options->restartInterval > 0) run.restartInterval = options->restartInterval;
    if (!options->ddtScheme.empty()) run.ddtScheme = options->ddtScheme;  // checked: runValidation
    run.plots = !options->noPlots;
    run.executor = executorFromOption(options->executor);
    run.commandLine = commandLine;
    // The table and figures are those of OUT as a whole: one validate per OUT.
    const RunLock lock(run.outDir.string(), commandLine);
    runValidation(run);
  });
}

void addWakeStatsCommand(CLI::App& app) {
  struct Options {
    std::string caseDir;
    double from = 0, to = 0;
    bool json = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* command = app.add_subcommand(
      "wake-stats",
      "Mean Cd, Cl amplitude and shedding frequency of a case's tapped cylinder over a window, "
      "from its sample files (works while the solver runs)");
  command->add_option("--case", options->caseDir, "Case folder")->required();
  command
      ->add_option("--from", options->from,
                   "Start of the window (the transient discarded before it), time units")
      ->check(CLI::NonNegativeNumber);
  command->add_option("--to", options->to, "End of the window (default: the last sample)")
      ->check(CLI::NonNegativeNumber);
  command->add_flag("--json", options->json, "Print every statistic as JSON");
  command->callback([options]() {
    const WakeStatistics s = caseWakeStatistics(options->caseDir, options->from, options->to);
    if (options->json) {
      std::cout << toJson(s).dump(2) << std::endl;
      return;
    }
    std::printf(
        "window %.4g .. %.4g (%d whole lift periods after t = %.4g)\n"
        "mean Cd %.4f  Cd amplitude %.4f  Cl amplitude %.4f  mean Cl %.4f\n"
        "lift frequency %.5f (FFT peak), %.5f (up-crossings)\n",
        s.windowStart, s.windowEnd, s.periods, s.transient, s.cdMean, s.cdAmplitude, s.clAmplitude,
        s.clMean, s.frequencyFft, s.frequencyCrossings);
  });
}

}  // namespace perceptfoam
