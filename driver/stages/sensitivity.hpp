// `driver sensitivity`: where on the cylinder an encoder "looks" (docs/paper.md section 7).
//
// For each model (a weights file of pretrain, perceive or rl, or a random initialisation) and a
// data set: S_i = mean over windows of sum over the window's steps tau of || d h_t / d p_{tau,i} ||
// (the hidden state's gradient with respect to tap i's raw pressure, by the learning module's own
// backward pass), normalised to max 1. OUT/ receives
//   sensitivity.csv    tap, theta_deg (from the upstream stagnation point, counter-clockwise),
//                      one column per model
//   sensitivity.json   the same with the model files, windows used, manifest
//   sensitivity.png    one ring per model on a shared colour scale (tools/plot_sensitivity.py)
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

namespace perceptfoam {

struct SensitivityModel {
  std::string label;  // column name, e.g. "pretrained after RL"
  std::string file;   // weights file; empty for a random initialisation
  std::uint64_t randomSeed = 0;
};

// "LABEL=FILE" or "LABEL=random:SEED". Throws naming the argument when malformed.
SensitivityModel parseSensitivityModel(const std::string& argument);

struct SensitivityOptions {
  std::vector<SensitivityModel> models;
  std::string data;
  std::string out;
  int window = 100;
  int windows = 200;  // evenly spaced over the set
  bool plot = true;
  std::vector<std::string> commandLine;
  std::ostream* progress = nullptr;
};

struct SensitivityResult {
  std::vector<std::string> labels;
  std::vector<std::vector<double>> maps;  // [model][tap], max 1
  int windowsUsed = 0;
};

SensitivityResult runSensitivity(const SensitivityOptions& options);

}  // namespace perceptfoam
