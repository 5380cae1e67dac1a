// The fluid environment's subcommands: gen-case, simulate, dataset.
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

#include "driver/cli/commands.hpp"
#include "driver/core/run_lock.hpp"
#include "driver/fluid/case_config.hpp"
#include "driver/fluid/case_writer.hpp"
#include "driver/fluid/simulate.hpp"
#include "driver/stages/dataset_runner.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;

void addGenCaseCommand(CLI::App& app, const CommandLine& commandLine) {
  struct Options {
    std::string config, out;
    bool force = false, helpConfig = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* command =
      app.add_subcommand("gen-case", "Write a runnable OpenFOAM case from a JSON config");
  command
      ->add_option("--config", options->config,
                   "JSON config (every field optional; see --help-config)")
      ->check(CLI::ExistingFile);
  command->add_option("--out", options->out, "Case folder to create");
  command->add_flag("--force", options->force, "Replace an existing case folder");
  command->add_flag("--help-config", options->helpConfig,
                    "Print every config field with its default and allowed range");
  command->callback([options, commandLine]() {
    if (options->helpConfig) {
      std::cout << caseConfigSchema().markdownTable();
      return;
    }
    if (options->out.empty()) throw std::runtime_error("gen-case: --out DIR is required");
    const CaseConfig config = options->config.empty()
                                  ? parseCaseConfig(nlohmann::json::object(), "<defaults>")
                                  : loadCaseConfig(options->config);
    // A case a running simulate (or dataset) holds is not replaced, not even with --force.
    if (fs::is_directory(options->out)) RunLock::refuseIfHeld(options->out);
    CaseWriterOptions writer = defaultCaseWriterOptions();
    writer.overwrite = options->force;
    const nlohmann::json description = writeCase(config, options->out, writer);
    std::cout << "gen-case: wrote " << options->out << " (" << config.preset << " mesh, "
              << description["derived"]["cells"] << " cells, deltaT "
              << description["derived"]["deltaT"] << ", endTime " << config.endTime
              << "); run it with " << (fs::path(options->out) / "Allrun").string() << "\n";
  });
}

void addSimulateCommand(CLI::App& app, const CommandLine& commandLine) {
  auto options = std::make_shared<SimulateOptions>();
  auto caseDir = std::make_shared<std::string>();
  CLI::App* command = app.add_subcommand(
      "simulate", "Run a case (resuming from its last written time) and write its samples as HDF5");
  command->add_option("--case", *caseDir, "Case folder written by gen-case")->required();
  command->add_option("--out", options->output,
                      "Data file (default CASE/samples.h5); a manifest JSON is written beside it");
  command->add_flag("--live", options->live,
                    "Send the agent's commands one move at a time through the coupling interface "
                    "(the case needs agent.waitForCommands true)");
  command
      ->add_option("--stall-timeout", options->run.stallTimeout,
                   "Wall seconds without a new sample before the solver counts as hung")
      ->check(CLI::PositiveNumber);
  auto endTime = std::make_shared<double>(0.0);
  command
      ->add_option("--end-time", *endTime,
                   "Run the case on to this time, after its endTime (the case is extended first)")
      ->check(CLI::PositiveNumber);
  command->callback([options, caseDir, endTime, commandLine]() {
    options->commandLine = commandLine;
    // One simulate per case folder (a missing folder is left to simulateCase's error).
    std::optional<RunLock> lock;
    if (fs::is_directory(*caseDir)) lock.emplace(*caseDir, commandLine);
    if (*endTime > 0) extendCase(*caseDir, *endTime);
    simulateCase(*caseDir, *options);
  });
}

void addDataSetCommand(CLI::App& app, const CommandLine& commandLine) {
  struct Options {
    std::vector<std::string> sets{"all"};
    std::string preset = "reduced", mesh = "small", out;
    int jobs = 1, retries = 2;
    double stallTimeout = 600;
    std::string executor = "local";
  };
  auto options = std::make_shared<Options>();
  CLI::App* command = app.add_subcommand(
      "dataset",
      "Make the paper's data sets (obstacle moving, agent on the centreline), resumable");
  command->add_option("--set", options->sets, "Sets to make: train test1 test2 test3 test4, or all")
      ->expected(1, -1);
  command->add_option("--preset", options->preset,
                      "reduced (train 1000 + tests 100 units), paper (5000 + 500), tiny (CI)");
  command->add_option("--mesh", options->mesh, "Mesh preset of the cases (small, medium, ...)");
  command->add_option("--out", options->out, "Folder of the case folders and data files")
      ->required();
  command->add_option("--jobs", options->jobs, "Sets run side by side (one serial solver per core)")
      ->check(CLI::Range(1, 64));
  command
      ->add_option("--stall-timeout", options->stallTimeout,
                   "Wall seconds without a new sample before a solver counts as hung")
      ->check(CLI::PositiveNumber);
  command
      ->add_option("--retries", options->retries,
                   "Restarts of a failed solver from its last written time before a set fails")
      ->check(CLI::Range(0, 100));
  command->add_option("--executor", options->executor,
                      "Where the solvers run: local (default), slurm (one job array), or a JSON "
                      "file of an executor section (docs/cluster.md)");
  command->callback([options, commandLine]() {
    DataSetPlan plan = dataSetPlan(options->preset);
    plan.mesh = options->mesh;
    DataSetRunOptions run;
    run.outDir = options->out;
    run.jobs = options->jobs;
    run.stallTimeout = options->stallTimeout;
    run.retries = options->retries;
    run.executor = executorFromOption(options->executor);
    run.commandLine = commandLine;
    makeDataSets(dataSetSpecs(plan, options->sets), run);
  });
}

}  // namespace perceptfoam
