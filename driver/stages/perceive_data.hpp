// The data of `driver perceive`: the target series (config `target`), the labelled windows of
// the training set (its label budget and validation slice in time) and of the test sets.
// Internal to the perceive stage.
#pragma once

#include <string>
#include <vector>

#include "driver/stages/perceive.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/perception_net.h"

namespace perceptfoam {

struct Target {
  std::string name, unit;
  std::vector<double> ofFrame;  // the target at each frame (NaN where it is not defined)
};

// The target series of a data set (config `target`); NaN where undefined (the velocity's ends,
// the forecast's last unit).
Target targetOf(const Series& s, const std::string& name);

// Scored windows of one series: starts, labels (1, n) in the target's units, label times.
struct Labelled {
  const Series* series = nullptr;
  std::vector<int> starts;
  learning::Mat<float> labels;
  std::vector<double> times;
};

// The frame whose target labels the window starting at `start`.
inline int labelFrame(int start, const PerceiveConfig& c) {
  return start + c.window - 1 - c.labelLag;
}

// Everything the agents train and are scored on.
struct PerceiveData {
  Series train;
  std::vector<Series> tests;
  Target trainTarget;
  int labelledFrames = 0, validationFrames = 0;
  int firstStart = 0, lastStart = 0;  // the training windows
  Labelled trainEval, validation;
  std::vector<Labelled> testData;
  double labelMean = 0, labelStd = 1;  // the head's labels are (label - mean) / std
};

// Loads options.train and options.tests and cuts them into labelled windows. The label budget
// and its validation slice lie in time: [0, split) trains, [split, labelled) selects, and no window
// of one holds a frame or a label of the other. Throws TrainingError naming the file and the field.
PerceiveData loadPerceiveData(const PerceiveConfig& c, const PerceiveOptions& options);

// The labels' standardisation of the head (labelMean, labelStd: the identity without
// standardiseLabels), `outputs` values each: what the weights files carry (label_mean, label_std)
// so that `driver infer` writes the head's outputs in the labels' units.
learning::Standardisation<float> labelStandardisation(const PerceiveData& d, int outputs);

}  // namespace perceptfoam
