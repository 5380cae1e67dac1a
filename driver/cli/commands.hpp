// The subcommands of `driver`. Each add...Command() registers one subcommand on the CLI11 app,
// with its options and a callback that does the work (main() only parses and reports errors).
// A new stage adds its own file with one such function and one line in main.cpp.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace perceptfoam {

// The full command line, for the manifests the commands write.
using CommandLine = std::vector<std::string>;

void addGenCaseCommand(CLI::App& app, const CommandLine& commandLine);
void addSimulateCommand(CLI::App& app, const CommandLine& commandLine);
void addDataSetCommand(CLI::App& app, const CommandLine& commandLine);
void addValidateCommand(CLI::App& app, const CommandLine& commandLine);
void addWakeStatsCommand(CLI::App& app);
void addPretrainCommand(CLI::App& app, const CommandLine& commandLine);
void addPerceiveCommand(CLI::App& app, const CommandLine& commandLine);
void addRlCommand(CLI::App& app, const CommandLine& commandLine);
void addSensitivityCommand(CLI::App& app, const CommandLine& commandLine);
void addInferCommand(CLI::App& app, const CommandLine& commandLine);
void addRestampWeightsCommand(CLI::App& app);
void addConfigDocsCommand(CLI::App& app);

}  // namespace perceptfoam
