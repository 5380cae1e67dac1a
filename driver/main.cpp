// `driver`: the command line of PerceptFoam. Each subcommand is a thin layer over a function of
// driver_core / driver_openfoam, so tests call the same code.
#include <CLI/CLI.hpp>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "driver/case_writer.hpp"
#include "driver/config.hpp"
#include "driver/dataset_runner.hpp"
#include "driver/simulate.hpp"

namespace fs = std::filesystem;
using namespace perceptfoam;

namespace {

CaseConfig configFromFile(const std::string& path) {
  return path.empty() ? parseCaseConfig(nlohmann::json::object(), "<defaults>")
                      : loadCaseConfig(path);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"PerceptFoam driver: OpenFOAM two-cylinder environment, perception and PPO"};
  app.require_subcommand(1);
  std::vector<std::string> commandLine(argv, argv + argc);

  // gen-case ---------------------------------------------------------------------------------
  CLI::App* genCase = app.add_subcommand("gen-case", "Write a runnable OpenFOAM case from a JSON config");
  std::string configPath, outDir;
  bool force = false, helpConfig = false;
  genCase->add_option("--config", configPath, "JSON config (every field optional; see --help-config)")
      ->check(CLI::ExistingFile);
  genCase->add_option("--out", outDir, "Case folder to create");
  genCase->add_flag("--force", force, "Replace an existing case folder");
  genCase->add_flag("--help-config", helpConfig, "Print every config field with default and range");

  // simulate ---------------------------------------------------------------------------------
  CLI::App* simulate = app.add_subcommand(
      "simulate", "Run a case (resuming from its last written time) and write its samples as HDF5");
  SimulateOptions simulateOptions;
  std::string caseDir;
  simulate->add_option("--case", caseDir, "Case folder written by gen-case")->required();
  simulate->add_option("--out", simulateOptions.output,
                       "Data file (default CASE/samples.h5); a manifest JSON is written beside it");
  simulate->add_flag("--live", simulateOptions.live,
                     "Send the agent's commands one move at a time through the coupling "
                     "interface (the case needs agent.waitForCommands true)");
  simulate->add_option("--stall-timeout", simulateOptions.run.stallTimeout,
                       "Wall seconds without a new sample before the solver counts as hung")
      ->check(CLI::PositiveNumber);

  // dataset ----------------------------------------------------------------------------------
  CLI::App* dataset = app.add_subcommand(
      "dataset", "Make the paper's data sets (obstacle moving, agent on the centreline), resumable");
  std::vector<std::string> setNames{"all"};
  std::string dataPreset = "reduced", dataMesh = "small", dataOut;
  int jobs = 1;
  dataset->add_option("--set", setNames, "Sets to make: train test1 test2 test3 test4, or all")
      ->expected(1, -1);
  dataset->add_option("--preset", dataPreset,
                      "reduced (train 1000 + tests 100 units), paper (5000 + 500), tiny (CI)");
  dataset->add_option("--mesh", dataMesh, "Mesh preset of the cases (small, medium, ...)");
  dataset->add_option("--out", dataOut, "Folder of the case folders and data files")->required();
  dataset->add_option("--jobs", jobs, "Sets run side by side (one serial solver per core)")
      ->check(CLI::Range(1, 64));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  try {
    if (*genCase) {
      if (helpConfig) {
        std::cout << caseConfigFieldTable();
        return 0;
      }
      if (outDir.empty()) throw std::runtime_error("gen-case: --out DIR is required");
      const CaseConfig config = configFromFile(configPath);
      CaseWriterOptions options = defaultCaseWriterOptions();
      options.overwrite = force;
      const nlohmann::json description = writeCase(config, outDir, options);
      std::cout << "gen-case: wrote " << outDir << " (" << config.preset << " mesh, "
                << description["derived"]["cells"] << " cells, deltaT "
                << description["derived"]["deltaT"] << ", endTime " << config.endTime
                << "); run it with " << (fs::path(outDir) / "Allrun").string() << "\n";
    } else if (*dataset) {
      DataSetPlan plan = dataSetPlan(dataPreset);
      plan.mesh = dataMesh;
      DataSetRunOptions options;
      options.outDir = dataOut;
      options.jobs = jobs;
      options.commandLine = commandLine;
      makeDataSets(dataSetSpecs(plan, setNames), options);
    } else if (*simulate) {
      simulateOptions.commandLine = commandLine;
      simulateCase(caseDir, simulateOptions);
    }
  } catch (const std::exception& e) {
    std::cerr << "driver: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
