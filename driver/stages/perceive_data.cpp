// The data of `driver perceive` (perceive_data.hpp).
#include "driver/stages/perceive_data.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "driver/core/numbers.hpp"

namespace perceptfoam {
using learning::Mat;

Target targetOf(const Series& s, const std::string& name) {
  Target t;
  t.name = name;
  const size_t n = size_t(s.frames());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  t.ofFrame.assign(n, nan);
  if (name == "obstacle_y") {
    t.unit = "D";
    t.ofFrame = s.obstacleY;
  } else if (name == "obstacle_velocity") {
    t.unit = "D per time unit";
    for (size_t i = 1; i + 1 < n; ++i)
      t.ofFrame[i] = (s.obstacleY[i + 1] - s.obstacleY[i - 1]) / (2 * s.sampleInterval);
  } else if (name == "obstacle_cl") {
    t.unit = "lift coefficient";
    t.ofFrame = s.obstacleCl;
  } else if (name == "agent_cd_forecast") {
    t.unit = "drag coefficient";
    const size_t ahead = size_t(std::max(1L, std::lround(1.0 / s.sampleInterval)));
    for (size_t i = 0; i + ahead < n; ++i) {
      double sum = 0;
      for (size_t j = 1; j <= ahead; ++j) sum += s.agentCd[i + j];
      t.ofFrame[i] = sum / double(ahead);
    }
  } else {
    throw TrainingError("perceive: unknown target '" + name + "'");
  }
  return t;
}

namespace {

// Window starts s in [first, last] whose label frame lies in [minLabelFrame, frames) with a
// defined target.
std::vector<int> windowsWithLabels(const Target& target, int first, int last, int stride,
                                   const PerceiveConfig& c, int minLabelFrame = 0) {
  std::vector<int> starts;
  // From the first start whose label frame is not before minLabelFrame, every stride-th.
  for (int s = std::max({first, 0, minLabelFrame - (c.window - 1 - c.labelLag)}); s <= last;
       s += stride) {
    const int f = labelFrame(s, c);
    if (f >= minLabelFrame && f < int(target.ofFrame.size()) &&
        std::isfinite(target.ofFrame[size_t(f)]))
      starts.push_back(s);
  }
  return starts;
}

Labelled labelled(const Series& s, const Target& target, std::vector<int> starts,
                  const PerceiveConfig& c) {
  Labelled l;
  l.series = &s;
  l.starts = std::move(starts);
  l.labels.resize(1, Eigen::Index(l.starts.size()));
  for (size_t i = 0; i < l.starts.size(); ++i) {
    const int frame = labelFrame(l.starts[i], c);
    l.labels(0, Eigen::Index(i)) = float(target.ofFrame[size_t(frame)]);
    l.times.push_back(s.time[size_t(frame)]);
  }
  return l;
}

}  // namespace

PerceiveData loadPerceiveData(const PerceiveConfig& c, const PerceiveOptions& options) {
  const int w = c.window;
  PerceiveData d;
  const auto checkSet = [&](const Series& s) {
    const int needed = std::max(w, c.labelLag + 1);
    if (s.frames() < needed)
      throw TrainingError(
          s.path + ": has " + std::to_string(s.frames()) + " samples; a window of " +
          std::to_string(w) + " frames with its label " + std::to_string(c.labelLag) +
          " frames before the window's end needs at least " + std::to_string(needed));
    const std::vector<double>& column = c.target == "obstacle_cl"         ? s.obstacleCl
                                        : c.target == "agent_cd_forecast" ? s.agentCd
                                                                          : s.obstacleY;
    const char* columnName = c.target == "obstacle_cl"         ? "obstacle_cl"
                             : c.target == "agent_cd_forecast" ? "agent_cd"
                                                               : "obstacle_y";
    for (double y : column)
      if (!std::isfinite(y))
        throw TrainingError(s.path + ": " + columnName +
                            " has non-finite values (no obstacle in this data set?)");
  };
  d.train = loadSeries(options.train, 0);  // the networks take its tap count
  checkSet(d.train);
  for (const std::string& path : options.tests) {
    d.tests.push_back(loadSeries(path, int(d.train.p.rows())));
    checkSet(d.tests.back());
    if (std::abs(d.tests.back().sampleInterval - d.train.sampleInterval) >
        1e-6 * d.train.sampleInterval)
      throw TrainingError(
          path + ": sample interval " + formatNumber(d.tests.back().sampleInterval) +
          " differs from the training set's " + formatNumber(d.train.sampleInterval));
  }

  // The label budget and its validation slice, in time: [0, split) trains, [split, labelled)
  // selects; no window of one holds a frame or a label of the other.
  d.labelledFrames = d.train.frames();
  if (c.labelUnits > 0) {
    d.labelledFrames = int(std::llround(c.labelUnits / d.train.sampleInterval));
    if (d.labelledFrames > d.train.frames())
      throw TrainingError(options.configPath +
                          ": field 'labelUnits' = " + formatNumber(c.labelUnits) + " exceeds the " +
                          formatNumber(d.train.sampleInterval * d.train.frames()) +
                          " time units of " + d.train.path);
  }
  d.validationFrames = int(std::llround(c.validationFraction * d.labelledFrames));
  const int split = d.labelledFrames - d.validationFrames;
  d.trainTarget = targetOf(d.train, c.target);
  const std::vector<int> trainStarts = windowsWithLabels(d.trainTarget, 0, split - w, 1, c);
  if (trainStarts.empty())
    throw TrainingError(d.train.path + ": no training window of " + std::to_string(w) +
                        " frames with a label fits in its first " + std::to_string(split) +
                        " labelled frames (labelUnits " + formatNumber(c.labelUnits) +
                        ", validationFraction " + formatNumber(c.validationFraction) + ")");
  d.firstStart = trainStarts.front(), d.lastStart = trainStarts.back();
  if (int(trainStarts.size()) != d.lastStart - d.firstStart + 1)
    throw TrainingError(d.train.path + ": the target " + c.target +
                        " is undefined inside the labelled span");
  d.trainEval = labelled(d.train, d.trainTarget,
                         evenlySpaced(d.firstStart, d.lastStart, c.trainEvalWindows), c);
  if (d.validationFrames > 0) {
    d.validation = labelled(
        d.train, d.trainTarget,
        windowsWithLabels(d.trainTarget, split, d.labelledFrames - w, c.evalStride, c, split), c);
    if (d.validation.starts.empty())
      throw TrainingError(d.train.path + ": the validation slice (" +
                          std::to_string(d.validationFrames) + " frames) holds no window of " +
                          std::to_string(w) + " frames with its label (raise validationFraction)");
  }
  for (const Series& s : d.tests) {
    const Target t = targetOf(s, c.target);
    d.testData.push_back(
        labelled(s, t, windowsWithLabels(t, 0, s.frames() - w, c.evalStride, c), c));
    if (d.testData.back().starts.empty())
      throw TrainingError(s.path + ": no window with a defined " + c.target + " label");
  }
  if (c.standardiseLabels) {
    std::vector<double> labels;
    for (int st = d.firstStart; st <= d.lastStart; ++st)
      labels.push_back(d.trainTarget.ofFrame[size_t(labelFrame(st, c))]);
    d.labelMean = meanOf(labels);
    d.labelStd = spreadOf(labels);
    if (!(d.labelStd > 0)) d.labelStd = 1;
  }
  return d;
}

learning::Standardisation<float> labelStandardisation(const PerceiveData& d, int outputs) {
  learning::Standardisation<float> s;
  s.mean = learning::Vec<float>::Constant(outputs, float(d.labelMean));
  s.std = learning::Vec<float>::Constant(outputs, float(d.labelStd));
  return s;
}

}  // namespace perceptfoam
