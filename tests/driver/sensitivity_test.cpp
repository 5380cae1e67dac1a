// `driver sensitivity` on a hand-built encoder whose answer is known: its input standardisation
// divides every tap but 0..9 by 1e9, so h_t depends on those ten taps only and the map must peak
// there and vanish elsewhere. Also the CSV, the JSON and a real figure.
#include "driver/stages/sensitivity.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "driver/core/dataset.hpp"
#include "driver/core/process.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/state_dict.h"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

void writeWaves(const std::string& path, int frames) {
  DataSet d;
  d.nTaps = 200;
  learning::Rng rng(4);
  for (int n = 0; n < frames; ++n) {
    const double t = 50 + 0.1 * n;
    d.time.push_back(t);
    for (auto* column : {&d.obstacleY, &d.agentY, &d.agentCl, &d.obstacleCl}) column->push_back(0);
    d.agentCd.push_back(0.6);
    d.obstacleCd.push_back(1.3);
    for (int i = 0; i < 200; ++i)
      d.p.push_back(float(std::cos(2 * M_PI * i / 200 - 1.5 * t) + 0.1 * rng.normal()));
  }
  d.manifest = {{"synthetic", "waves"}};
  writeDataSet(path, d);
}

TEST(Sensitivity, AnEncoderThatReadsTapsZeroToNinePeaksThere) {
  TempFolder dir;
  const std::string data = dir.file("waves.h5");
  writeWaves(data, 60);
  learning::PerceptionNet<float> net(learning::PerceptionConfig{}, 3);
  net.encoder.standardisation = learning::Standardisation<float>::identity(200);
  for (int i = 10; i < 200; ++i) net.encoder.standardisation.std(i) = 1e9f;
  const std::string weights = dir.file("taps0to9.json");
  learning::save_weights(weights, net);

  SensitivityOptions o;
  o.models = {parseSensitivityModel("reads 0-9=" + weights),
              parseSensitivityModel("random=random:5")};
  o.data = data;
  o.out = dir.file("out");
  o.window = 10;
  o.windows = 6;
  std::ostringstream progress;
  o.progress = &progress;
  const SensitivityResult r = runSensitivity(o);
  ASSERT_EQ(r.maps.size(), 2u);
  ASSERT_EQ(r.maps[0].size(), 200u);
  EXPECT_EQ(r.windowsUsed, 6);
  const std::vector<double>& s = r.maps[0];
  const auto peak = std::max_element(s.begin(), s.end());
  EXPECT_DOUBLE_EQ(*peak, 1.0);
  EXPECT_LT(peak - s.begin(), 10);
  for (int i = 10; i < 200; ++i) EXPECT_LT(s[size_t(i)], 1e-6) << "tap " << i;
  double inside = 0;
  for (int i = 0; i < 10; ++i) inside += s[size_t(i)];
  EXPECT_GT(inside / 10, 0.1);
  // The random model (same standardisation, taken from the first file) sees the same ten taps.
  EXPECT_LT(std::max_element(r.maps[1].begin(), r.maps[1].end()) - r.maps[1].begin(), 10);

  // CSV: header and one row per tap.
  std::ifstream csv(o.out + "/sensitivity.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "tap,theta_deg,reads 0-9,random");
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 200);

  // The figure is a real picture: a few kB at least, and not one flat colour.
  const std::string png = o.out + "/sensitivity.png";
  if (std::optional<std::string> check = captureOutput(
          {"/usr/bin/python3", "-c",
           "import sys, matplotlib.image as m; a = m.imread(sys.argv[1]); print(float(a.std()))",
           png},
          60)) {
    EXPECT_GT(std::stod(*check), 0.05) << png;
    EXPECT_GT(std::filesystem::file_size(png), 20000u);
  } else {
    GTEST_SKIP() << "no matplotlib for /usr/bin/python3: " << progress.str();
  }
}

TEST(Sensitivity, BadModelArgumentsAndDataAreNamed) {
  EXPECT_THROW(parseSensitivityModel("nolabel"), TrainingError);
  EXPECT_THROW(parseSensitivityModel("x=random:-1"), TrainingError);
  TempFolder dir;
  SensitivityOptions o;
  o.models = {parseSensitivityModel("a=" + dir.file("missing.json"))};
  o.data = dir.file("waves.h5");
  o.out = dir.file("out");
  try {
    runSensitivity(o);
    FAIL() << "a missing weights file must be an error";
  } catch (const TrainingError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.json: no such file"), std::string::npos);
  }
  writeWaves(o.data, 20);
  o.models = {parseSensitivityModel("a=random:1")};
  o.window = 50;
  try {
    runSensitivity(o);
    FAIL() << "a window longer than the set must be an error";
  } catch (const TrainingError& e) {
    EXPECT_NE(std::string(e.what()).find("fewer than the window of 50"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace perceptfoam
