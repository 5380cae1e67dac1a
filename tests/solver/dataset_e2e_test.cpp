// The data pipeline end to end on the real solver, as short as CI allows: the five sets of
// `driver dataset --preset tiny` (made once for the suite by ctest's fixture test
// solver.tiny_datasets, as they take minutes), then `driver pretrain` and `driver perceive` on
// those files, all through the command line as a user runs them. What is checked is the machinery
// and the properties each set promises (shapes, timing, the obstacle's motion, forces in a
// physical band), not converged physics or a learning result.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

#include "driver/core/dataset.hpp"
#include "driver/core/process.hpp"
#include "driver/stages/dataset_runner.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/state_dict.h"

namespace perceptfoam {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

const std::vector<std::string> kSets = {"train", "test1", "test2", "test3", "test4"};

struct DriverRun {
  ProcessStatus status;
  std::string output;  // the end of stdout and stderr together
};

// Runs the driver executable (no shell) with its output in `log` (started afresh); the last 80
// lines of it are enough for the error messages and keep a failed data-set run's report short.
DriverRun runDriver(const std::vector<std::string>& args, const fs::path& log,
                    double timeoutSeconds) {
  std::vector<std::string> argv = {PERCEPTFOAM_DRIVER_EXECUTABLE};
  argv.insert(argv.end(), args.begin(), args.end());
  fs::remove(log);
  ChildProcess child = ChildProcess::start(argv, "", {}, log.string());
  std::optional<ProcessStatus> status = child.waitFor(timeoutSeconds);
  if (!status) status = child.terminate();
  return {*status, tailOfFile(log.string(), 80)};
}

void writeJson(const fs::path& path, const json& j) { std::ofstream(path) << j.dump(2); }

double meanOf(const std::vector<double>& v) {
  return std::accumulate(v.begin(), v.end(), 0.0) / double(v.size());
}

bool allFinite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

// Runs of consecutive samples with the same obstacle y (first and last index): the holds.
std::vector<std::pair<std::size_t, std::size_t>> holdsOf(const std::vector<double>& y) {
  std::vector<std::pair<std::size_t, std::size_t>> holds;
  for (std::size_t i = 0; i + 1 < y.size();) {
    std::size_t j = i;
    while (j + 1 < y.size() && y[j + 1] == y[i]) ++j;
    if (j > i) holds.emplace_back(i, j);
    i = j + 1;
  }
  return holds;
}

class TinyDataSets : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::path(PERCEPTFOAM_TEST_WORK_DIR) / "TinyDataSets";
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }

  // A set of the fixture's folder (the driver's --out there).
  static std::string data(const std::string& set) {
    return (fs::path(PERCEPTFOAM_TINY_DATASETS) / (set + ".h5")).string();
  }

  void SetUp() override {
    for (const std::string& set : kSets) {
      ASSERT_TRUE(fs::exists(data(set)))
          << data(set) << " is missing: the sets are made by ctest's fixture test "
          << "solver.tiny_datasets (ctest -R dataset_e2e runs it first), or by hand with "
          << "driver dataset --preset tiny --set all --jobs 2 --out " << PERCEPTFOAM_TINY_DATASETS;
    }
  }

  static fs::path dir_;  // this suite's own outputs (pretraining, perception, bad input)
};

fs::path TinyDataSets::dir_;

// Every set: the shapes the readers expect, one sample every 0.1 from just after the discarded
// transient, finite values, the agent held on the centreline, forces in a physical band.
TEST_F(TinyDataSets, EverySetHasItsShapeTimingAndPhysicalForces) {
  const DataSetPlan plan = dataSetPlan("tiny");
  for (const std::string& set : kSets) {
    SCOPED_TRACE(set);
    const DataSet d = readDataSet(data(set));
    const double length = set == "train" ? plan.trainLength : plan.testLength;
    const std::size_t n = std::size_t(std::llround(length / 0.1));
    ASSERT_EQ(d.size(), n);
    EXPECT_EQ(d.nTaps, 200u);
    EXPECT_EQ(d.p.size(), n * 200);
    for (const std::vector<double>* column :
         {&d.agentY, &d.obstacleY, &d.agentCd, &d.agentCl, &d.obstacleCd, &d.obstacleCl}) {
      ASSERT_EQ(column->size(), n);
      EXPECT_TRUE(allFinite(*column));
    }
    EXPECT_TRUE(std::all_of(d.p.begin(), d.p.end(), [](float x) { return std::isfinite(x); }));

    // The first kept sample is the first one after the transient, then exactly every 0.1.
    EXPECT_NEAR(d.time.front(), plan.transient + 0.1, 1e-9);
    for (std::size_t i = 1; i < n; ++i) {
      ASSERT_NEAR(d.time[i] - d.time[i - 1], 0.1, 1e-9) << "at t = " << d.time[i];
      ASSERT_NEAR(d.time[i], plan.transient + 0.1 * double(i + 1), 1e-9);
    }
    EXPECT_EQ(d.manifest.at("dataSet").at("name"), set);
    EXPECT_EQ(d.manifest.at("dataSet").at("samples"), n);
    EXPECT_DOUBLE_EQ(d.manifest.at("dataSet").at("transientDiscarded").get<double>(),
                     plan.transient);

    // The agent stays put on the centreline. Not exactly at 0: the solver records y = -2.1e-17
    // there (and the fixed obstacle 2.9e-17), hence "constant and within 1e-12 of 0".
    for (std::size_t i = 0; i < n; ++i) {
      ASSERT_EQ(d.agentY[i], d.agentY[0]) << "the agent moved at t = " << d.time[i];
      ASSERT_LE(std::abs(d.obstacleY[i]), 1.0) << "t = " << d.time[i];
    }
    EXPECT_NEAR(d.agentY[0], 0.0, 1e-12);
    // The tiny sets cover t 1-11 after the impulsive start, before the wake shields the agent
    // (0.8-0.9 in the developed reduced sets): measured agent 1.14-1.37, obstacle 1.38-1.61.
    // A sign, scale or coefficient-reference error lands outside these bands; the developed
    // flow's physics is pinned by Shedding.ThreePeriodsFromTheDevelopedStateMatchTheLongRun.
    const double agentCd = meanOf(d.agentCd), obstacleCd = meanOf(d.obstacleCd);
    EXPECT_GT(agentCd, 0.9);
    EXPECT_LT(agentCd, 1.7);
    EXPECT_GT(obstacleCd, 1.1);
    EXPECT_LT(obstacleCd, 1.9);
    std::cout << set << ": " << n << " samples, t " << d.time.front() << "-" << d.time.back()
              << ", mean Cd agent " << agentCd << ", obstacle " << obstacleCd << ", obstacle y "
              << *std::min_element(d.obstacleY.begin(), d.obstacleY.end()) << ".."
              << *std::max_element(d.obstacleY.begin(), d.obstacleY.end()) << std::endl;
  }
}

// The obstacle moves as its set's mode says: computed from the recorded positions, independently
// of the trajectory code.
TEST_F(TinyDataSets, ObstacleFollowsTheModeOfEachSet) {
  const DataSetPlan plan = dataSetPlan("tiny");
  const DataSet train = readDataSet(data("train")), test1 = readDataSet(data("test1"));
  const DataSet test2 = readDataSet(data("test2")), test3 = readDataSet(data("test3"));
  const DataSet test4 = readDataSet(data("test4"));

  // Random: a chain of moves without gaps (y never holds), and each seed its own chain.
  for (const DataSet* d : {&train, &test1}) {
    EXPECT_EQ(d->manifest.at("dataSet").at("obstacleMode"), "random");
    EXPECT_TRUE(holdsOf(d->obstacleY).empty());
    const auto [lo, hi] = std::minmax_element(d->obstacleY.begin(), d->obstacleY.end());
    EXPECT_GT(*hi - *lo, 0.2) << "hardly moves";
  }
  double seedDifference = 0;
  for (std::size_t i = 0; i < test1.size(); ++i) {
    ASSERT_DOUBLE_EQ(train.time[i], test1.time[i]);
    seedDifference = std::max(seedDifference, std::abs(train.obstacleY[i] - test1.obstacleY[i]));
  }
  EXPECT_GT(seedDifference, 0.5) << "seeds 1 and 2 give (nearly) the same trajectory";

  // Intermittent: holds of exactly `pause` between moves; holds cut by the ends of the set are
  // not longer.
  EXPECT_EQ(test2.manifest.at("dataSet").at("obstacleMode"), "intermittent");
  EXPECT_DOUBLE_EQ(test2.manifest.at("config").at("obstacle").at("pause").get<double>(),
                   plan.pause);
  int wholeHolds = 0;
  for (const auto& [first, last] : holdsOf(test2.obstacleY)) {
    const double held = test2.time[last] - test2.time[first];
    SCOPED_TRACE("hold from t = " + std::to_string(test2.time[first]));
    if (first > 0 && last + 1 < test2.size()) {
      EXPECT_NEAR(held, plan.pause, 1e-9);
      ++wholeHolds;
    } else {
      EXPECT_LE(held, plan.pause + 1e-9);
    }
  }
  EXPECT_GE(wholeHolds, 1);

  // One-sided sinusoid: y = 0.5 + 0.5 sin(2 pi (t - T/4) / T), T = 20, never below 0.
  EXPECT_EQ(test3.manifest.at("dataSet").at("obstacleMode"), "sinusoid");
  for (std::size_t i = 0; i < test3.size(); ++i) {
    const double t = test3.time[i], y = test3.obstacleY[i];
    ASSERT_GE(y, -1e-12) << "t = " << t;
    ASSERT_LE(y, 1.0) << "t = " << t;
    ASSERT_NEAR(y, 0.5 + 0.5 * std::sin(2 * M_PI * (t - 5) / 20), 1e-9) << "t = " << t;
  }

  // Fixed: on the centreline throughout (no startup kick left in the kept samples).
  EXPECT_EQ(test4.manifest.at("dataSet").at("obstacleMode"), "fixed");
  ASSERT_EQ(holdsOf(test4.obstacleY).size(), 1u);
  EXPECT_EQ(holdsOf(test4.obstacleY)[0], std::make_pair(std::size_t(0), test4.size() - 1));
  EXPECT_NEAR(test4.obstacleY[0], 0.0, 1e-12);
}

// A few pretraining steps on the real training set (window 10 = 1 unit), then perception on the
// four test sets starting from that encoder: the files users and later stages rely on.
TEST_F(TinyDataSets, PretrainLossFallsAndPerceiveRunsOnItsEncoder) {
  const fs::path run = dir_ / "pretrain";
  fs::remove_all(run);
  writeJson(dir_ / "pretrain.json", {{"window", 10},
                                     {"batchSize", 16},
                                     {"chunks", 2},
                                     {"steps", 60},
                                     {"logEvery", 5},
                                     {"checkpointEvery", 30},
                                     {"learningRate", 1e-3},
                                     {"validationFraction", 0.2},
                                     {"validationWindows", 64}});
  const DriverRun pretrain = runDriver({"pretrain", "--data", data("train"), "--out", run.string(),
                                        "--config", (dir_ / "pretrain.json").string(), "--no-plot"},
                                       dir_ / "pretrain.log", 300);
  ASSERT_TRUE(pretrain.status.succeeded()) << pretrain.output;

  const std::vector<json> lines = readJsonLines((run / "loss.jsonl").string());
  ASSERT_EQ(lines.size(), 13u);  // steps 0, 5, ..., 60
  std::vector<double> trainLoss;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    EXPECT_EQ(lines[i].at("step"), 5 * i);
    EXPECT_TRUE(std::isfinite(lines[i].at("val_loss").get<double>())) << lines[i];
    if (i == 0) continue;  // the untrained network: no training loss yet
    for (const char* key : {"train_loss", "collapse", "grad_norm", "val_collapse"}) {
      EXPECT_TRUE(std::isfinite(lines[i].at(key).get<double>())) << key << ": " << lines[i];
    }
    trainLoss.push_back(lines[i].at("train_loss").get<double>());
    EXPECT_GE(trainLoss.back(), -2.0);
    EXPECT_LE(trainLoss.back(), 2.0);
  }
  // Falling: the mean of the last three logged training losses below that of the first three
  // (each the mean over 5 steps, so a single noisy batch does not decide it), and the held-out
  // loss below the untrained network's. Measured on these files with seeds 1-8: the first fell
  // by 0.46-1.11 (seed 1: 1.08), the second by 1.31-2.29; lr 3e-3 fell less (0.36-0.50) and
  // spiked once at step 35.
  const double early = (trainLoss[0] + trainLoss[1] + trainLoss[2]) / 3;
  const double late = (trainLoss[9] + trainLoss[10] + trainLoss[11]) / 3;
  EXPECT_LT(late, early - 0.2) << pretrain.output;
  EXPECT_LT(lines.back().at("val_loss").get<double>(),
            lines.front().at("val_loss").get<double>() - 0.5)
      << pretrain.output;
  std::cout << "pretrain: training loss " << early << " (steps 1-15) -> " << late
            << " (steps 46-60), validation loss " << lines.front().at("val_loss") << " -> "
            << lines.back().at("val_loss") << std::endl;

  // The weights file loads back: as a whole network, and as perceive takes it (encoder + GRU
  // with the standardisation, into a fresh net).
  const std::string encoder = (run / "encoder.json").string();
  const auto net = learning::load_perception_net<float>(encoder);
  EXPECT_TRUE(net.has_head("head1"));
  EXPECT_TRUE(net.has_head("head2"));
  learning::PerceptionNet<float> fresh(learning::PerceptionConfig{}, 7);
  learning::LoadOptions encoderOnly;
  encoderOnly.only = {"encoder", "gru"};
  ASSERT_NO_THROW(learning::load_weights(encoder, fresh, encoderOnly));
  EXPECT_TRUE(fresh.encoder.standardisation.mean == net.encoder.standardisation.mean);
  EXPECT_TRUE(fresh.encoder.standardisation.std == net.encoder.standardisation.std);
  EXPECT_NE(fresh.encoder.standardisation.std(0), 1.0f) << "the standardisation was not fitted";

  const fs::path perceive = dir_ / "perceive";
  fs::remove_all(perceive);
  writeJson(dir_ / "perceive.json", {{"window", 10},
                                     {"labelLag", 5},
                                     {"batchSize", 16},
                                     {"chunks", 2},
                                     {"steps", 30},
                                     {"evalEvery", 10},
                                     {"trainEvalWindows", 64},
                                     {"seeds", 1}});
  const DriverRun perceiveRun =
      runDriver({"perceive", "--train", data("train"), "--test", data("test1"), data("test2"),
                 data("test3"), data("test4"), "--pretrained", encoder, "--out", perceive.string(),
                 "--config", (dir_ / "perceive.json").string(), "--no-plot"},
                dir_ / "perceive.log", 300);
  ASSERT_TRUE(perceiveRun.status.succeeded()) << perceiveRun.output;

  ASSERT_TRUE(fs::exists(perceive / "log.jsonl"));
  ASSERT_TRUE(fs::exists(perceive / "summary.json"));
  const std::vector<json> log = readJsonLines((perceive / "log.jsonl").string());
  ASSERT_EQ(log.size(), 2u * 4u);  // agents x (steps 0, 10, 20, 30)
  std::map<std::string, int> perAgent;
  for (const json& l : log) {
    ++perAgent[l.at("agent").get<std::string>()];
    EXPECT_TRUE(std::isfinite(l.at("train_mse").get<double>())) << l;
    EXPECT_TRUE(std::isfinite(l.at("test_mse_mean").get<double>())) << l;
    for (const char* set : {"test1", "test2", "test3", "test4"}) {
      ASSERT_TRUE(l.at("test_mse").contains(set)) << l;
      EXPECT_TRUE(std::isfinite(l.at("test_mse").at(set).get<double>())) << l;
    }
  }
  EXPECT_EQ(perAgent["pretrained"], 4);
  EXPECT_EQ(perAgent["baseline"], 4);
  const json summary = learning::read_json_file((perceive / "summary.json").string());
  for (const char* agent : {"pretrained", "baseline"}) {
    ASSERT_TRUE(summary.at("agents").contains(agent)) << summary;
    EXPECT_TRUE(std::isfinite(summary["agents"][agent].at("minTestMseMean").get<double>()));
  }
  EXPECT_TRUE(std::isfinite(summary.at("ratioOfMeans").get<double>()));
  std::cout << "perceive: min mean test MSE pretrained "
            << summary["agents"]["pretrained"]["minTestMseMean"] << ", baseline "
            << summary["agents"]["baseline"]["minTestMseMean"] << std::endl;
}

// Bad input on the real files, through the command line: a non-zero exit and a message that
// names the file (the messages themselves are tested on synthetic files in
// tests/driver/learning_stages_test.cpp; this checks they reach the user).
TEST_F(TinyDataSets, BadInputExitsNonZeroNamingTheFile) {
  const auto expectFailure = [](const DriverRun& r, const std::string& message) {
    EXPECT_FALSE(r.status.succeeded()) << r.output;
    EXPECT_NE(r.output.find(message), std::string::npos) << "expected \"" << message << "\" in:\n"
                                                         << r.output;
  };
  const std::string missing = (fs::path(PERCEPTFOAM_TINY_DATASETS) / "test9.h5").string();
  const fs::path out = dir_ / "bad";
  fs::remove_all(out);

  expectFailure(runDriver({"pretrain", "--data", missing, "--out", (out / "pre1").string()},
                          dir_ / "bad1.log", 60),
                missing + ": data set not found");
  // 100 training samples, 80 of them in the training split.
  writeJson(dir_ / "long_pretrain.json", {{"window", 100}, {"validationFraction", 0.2}});
  expectFailure(runDriver({"pretrain", "--data", data("train"), "--out", (out / "pre2").string(),
                           "--config", (dir_ / "long_pretrain.json").string()},
                          dir_ / "bad2.log", 60),
                data("train") + ": a window of 100 frames plus 2 targets needs 102 frames, the " +
                    "training split has 80 (100 samples, validationFraction 0.2)");

  EXPECT_TRUE(!fs::exists(out / "pre2") || fs::is_empty(out / "pre2"))
      << "a failed run wrote files";

  // (With the default window of 100 the training set itself is too short: a small one.)
  writeJson(dir_ / "short_perceive.json", {{"window", 10}, {"labelLag", 5}});
  expectFailure(
      runDriver({"perceive", "--train", data("train"), "--test", data("test1"), missing, "--out",
                 (out / "per1").string(), "--config", (dir_ / "short_perceive.json").string()},
                dir_ / "bad3.log", 60),
      missing + ": data set not found");
  EXPECT_FALSE(fs::exists(out / "per1" / "summary.json"));
  // Each test set has 50 samples; the training set's 100 would take the window.
  writeJson(dir_ / "long_perceive.json", {{"window", 60}, {"labelLag", 5}});
  expectFailure(
      runDriver({"perceive", "--train", data("train"), "--test", data("test1"), "--out",
                 (out / "per2").string(), "--config", (dir_ / "long_perceive.json").string()},
                dir_ / "bad4.log", 60),
      data("test1") + ": has 50 samples; a window of 60 frames with its label 5 frames before " +
          "the window's end needs at least 60");
  EXPECT_FALSE(fs::exists(out / "per2" / "summary.json"));
}

}  // namespace
}  // namespace perceptfoam
