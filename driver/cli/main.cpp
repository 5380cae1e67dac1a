// `driver`: the command line of PerceptFoam. Each subcommand lives in its own file (commands.hpp)
// as a thin layer over functions of driver_core / driver_openfoam, so tests call the same code.
#include <CLI/CLI.hpp>
#include <iostream>

#include "driver/cli/commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"PerceptFoam driver: OpenFOAM two-cylinder environment, perception and PPO"};
  app.require_subcommand(1);
  const perceptfoam::CommandLine commandLine(argv, argv + argc);

  perceptfoam::addGenCaseCommand(app, commandLine);
  perceptfoam::addSimulateCommand(app, commandLine);
  perceptfoam::addDataSetCommand(app, commandLine);
  perceptfoam::addValidateCommand(app, commandLine);
  perceptfoam::addWakeStatsCommand(app);
  perceptfoam::addPretrainCommand(app, commandLine);
  perceptfoam::addPerceiveCommand(app, commandLine);
  perceptfoam::addRlCommand(app, commandLine);
  perceptfoam::addSensitivityCommand(app, commandLine);
  perceptfoam::addInferCommand(app, commandLine);
  perceptfoam::addRestampWeightsCommand(app);
  perceptfoam::addConfigDocsCommand(app);

  try {
    app.parse(argc, argv);  // runs the chosen subcommand's callback
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "driver: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
