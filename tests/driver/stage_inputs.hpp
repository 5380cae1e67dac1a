// Small inputs of the learning stages, shared by the driver's tests and the fault suite: a
// synthetic data set, a tiny pretrain config, and options for short pretrain and synthetic rl runs
// (no solver in any of them).
#pragma once

#include <cmath>
#include <ostream>
#include <string>

#include "driver/core/dataset.hpp"
#include "driver/stages/pretrain.hpp"
#include "driver/stages/rl.hpp"
#include "learning/rng.h"

namespace perceptfoam {

// The synthetic obstacle's position: two sines, so that no single frequency predicts it.
inline double waveObstacleY(double t, double phase) {
  return 0.6 * std::sin(2 * M_PI * t / 9.7 + phase) +
         0.3 * std::sin(2 * M_PI * t / 3.1 + 2 * phase);
}

// A travelling wave round the cylinder whose shape carries the obstacle position `delay` frames
// late, the way the wake carries it to the agent: `frames` samples 0.1 apart from t = 50,
// p_i(t) = cos(2 pi i / taps - 2 t) + y(t - delay) cos(4 pi i / taps) + noise; obstacle_y holds
// y(t), agent_cd 1.4 + 0.2 y(t - delay), obstacle_cl cos(2 pi t / 3.1 + 2 phase) (in step with
// y's faster sine).
inline DataSet waveDataSet(int frames, double phase = 0.3, int delay = 4, size_t taps = 200) {
  DataSet d;
  d.nTaps = taps;
  learning::Rng rng(static_cast<uint64_t>(phase * 1000) + 7);
  for (int n = 0; n < frames; ++n) {
    const double t = 50.0 + 0.1 * n;
    d.time.push_back(t);
    d.obstacleY.push_back(waveObstacleY(t, phase));
    d.agentY.push_back(0);
    const double late = waveObstacleY(t - 0.1 * delay, phase);
    d.agentCd.push_back(1.4 + 0.2 * late);  // the wake's drag follows the obstacle, late
    d.agentCl.push_back(0);
    d.obstacleCd.push_back(1.3);
    d.obstacleCl.push_back(std::cos(2 * M_PI * t / 3.1 + 2 * phase));  // a shedding phase
    for (size_t i = 0; i < taps; ++i) {
      const double a = 2 * M_PI * double(i) / double(taps);
      d.p.push_back(float(std::cos(a - 2 * t) + late * std::cos(2 * a) + 0.05 * rng.normal()));
    }
  }
  d.manifest = {{"synthetic", "travelling wave"}, {"phase", phase}};
  return d;
}

// 40 steps, a log line every 5, a checkpoint every 10.
inline nlohmann::json tinyPretrainConfig() {
  return {{"window", 8},
          {"batchSize", 16},
          {"chunks", 2},
          {"steps", 40},
          {"logEvery", 5},
          {"checkpointEvery", 10},
          {"learningRate", 3e-3},
          {"validationFraction", 0.2},
          {"validationWindows", 64}};
}

inline PretrainOptions pretrainOptions(const std::string& data, const std::string& out,
                                       const std::string& config, std::ostream& log) {
  PretrainOptions o;
  o.data = data;
  o.out = out;
  o.configPath = config;
  o.plot = false;
  o.progress = &log;
  return o;
}

// A baseline learner of the reduced preset on the synthetic drag landscape.
inline RlOptions syntheticRlOptions(const std::string& out, const std::string& config,
                                    std::ostream* log = nullptr) {
  RlOptions o;
  o.out = out;
  o.preset = "reduced";
  o.configPath = config;
  o.environment = "synthetic";
  o.encoders = {"baseline"};
  o.plot = false;
  o.progress = log;
  return o;
}

// The message of what f throws, "(no error)" when it returns.
template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace perceptfoam
