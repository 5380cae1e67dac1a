// Solver-side fault injection on the real solver (rows of the fault table, tests/faults):
//   - a data set whose solver is killed (SIGKILL) and, after the restart, hung (SIGSTOP past the
//     stall timeout, 40 s here: a loaded machine needs ~20 s to start a solver): the driver
//     restarts it from the last written time each time and the data file equals an undisturbed
//     run's;
//   - a diverging flow (negative viscosity): stopped with a message naming the case, the
//     quantity that blew up and the cure, not retried, and no data file written as if whole.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <regex>
#include <thread>

#include "driver/core/dataset.hpp"
#include "driver/core/file_util.hpp"
#include "driver/core/process.hpp"
#include "driver/core/sample_file.hpp"
#include "driver/stages/training_data.hpp"
#include "solver_test_support.hpp"
#include "tests/faults/fault_table.hpp"

namespace perceptfoam {
namespace {

using testing::solverIn;

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

ChildProcess startDriver(const std::string& arguments, const fs::path& log) {
  return ChildProcess::start(
      {"/bin/sh", "-c", std::string("exec '") + PERCEPTFOAM_DRIVER_EXECUTABLE + "' " + arguments},
      "", {}, log.string());
}

// Waits until the case's solver has sampled past `time` in its current run; returns its pid.
std::optional<int> solverPast(const fs::path& caseDir, double time, double seconds) {
  const Clock::time_point start = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - start).count() < seconds) {
    const std::optional<int> pid = solverIn(caseDir);
    const fs::path samples = caseDir / "postProcessing" / "agentTaps";
    if (pid && fs::is_directory(samples)) {
      try {
        const MergedSamples merged = readMergedSamples(samples.string());
        // The newest run's samples: the last file's last sample.
        if (!merged.samples.empty() && merged.samples.back().time > time) return pid;
      } catch (const std::exception&) {
        // a line being written: try again
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return std::nullopt;
}

TEST(DataSetFaults, KilledAndHungSolversAreRestartedAndTheFileEqualsAnUndisturbedOne) {
  const fs::path dir = testing::testCaseDir();
  fs::create_directories(dir);
  const std::string set = " dataset --preset tiny --set test4 --stall-timeout 40 --out ";
  ChildProcess reference = startDriver(set + (dir / "whole").string(), dir / "whole.log");
  ASSERT_TRUE(reference.waitFor(900)->succeeded()) << tailOfFile((dir / "whole.log").string(), 30);

  ChildProcess disturbed = startDriver(set + (dir / "part").string(), dir / "part.log");
  const fs::path caseDir = dir / "part" / "test4";
  int killed = 0, stopped = 0;
  // SIGKILL once it has sampled past t = 2; then SIGSTOP the restarted solver past t = 3.
  if (const std::optional<int> pid = solverPast(caseDir, 2.0, 300)) {
    ::kill(*pid, SIGKILL);
    ++killed;
  }
  std::this_thread::sleep_for(std::chrono::seconds(2));
  if (const std::optional<int> pid = solverPast(caseDir, 3.0, 300)) {
    ::kill(*pid, SIGSTOP);
    ++stopped;
  }
  const std::optional<ProcessStatus> status = disturbed.waitFor(900);
  ASSERT_TRUE(status && status->succeeded()) << tailOfFile((dir / "part.log").string(), 40);
  EXPECT_EQ(killed, 1);
  EXPECT_EQ(stopped, 1);

  const std::vector<nlohmann::json> events =
      readJsonLines((dir / "part" / "events.jsonl").string());
  ASSERT_EQ(events.size(), 2u) << "one restart per fault";
  EXPECT_EQ(events[0].at("event"), "solver_restarted");
  EXPECT_NE(events[0].at("error").get<std::string>().find("killed by signal 9"), std::string::npos)
      << events[0].dump();
  EXPECT_NE(events[1].at("error").get<std::string>().find("no sample for 40 wall seconds"),
            std::string::npos)
      << events[1].dump();

  const DataSet a = readDataSet((dir / "whole" / "test4.h5").string());
  const DataSet b = readDataSet((dir / "part" / "test4.h5").string());
  // The case writes no fields before its end, so each restart recomputes from t = 0, and the
  // solver is deterministic: the files agree bit for bit.
  const bool equal = a.size() == 50 && a.time == b.time && a.agentCd == b.agentCd &&
                     a.obstacleY == b.obstacleY && a.p == b.p;
  EXPECT_TRUE(equal) << "the disturbed data set differs from the undisturbed one";
  recordFault("solver SIGKILL mid-run (data set)", killed, equal ? killed : 0, equal ? 0 : killed);
  recordFault("solver hung (SIGSTOP) past the stall timeout (data set)", stopped,
              equal ? stopped : 0, equal ? 0 : stopped);
}

TEST(SolverFaults, ADivergingFlowStopsWithAClearMessageAndNoDataFile) {
  const fs::path dir = testing::testCaseDir();
  fs::create_directories(dir);
  const fs::path caseDir = dir / "case";
  const fs::path config = dir / "config.json";
  writeFileAtomically(config.string(), R"({"endTime": 3, "writeInterval": 3})");
  ChildProcess gen = startDriver(
      "gen-case --config " + config.string() + " --out " + caseDir.string(), dir / "gen.log");
  ASSERT_TRUE(gen.waitFor(120)->succeeded()) << tailOfFile((dir / "gen.log").string(), 20);
  // Forced divergence: a negative viscosity amplifies every disturbance.
  const fs::path transport = caseDir / "constant" / "transportProperties";
  std::string text = readWholeFile(transport.string());
  text = std::regex_replace(text, std::regex(R"(\nnu\s+\$nu;)"), "\nnu              -0.5;");
  ASSERT_NE(text.find("-0.5;"), std::string::npos) << "no nu entry in " << transport;
  writeFileAtomically(transport.string(), text);

  ChildProcess simulate = startDriver("simulate --case " + caseDir.string(), dir / "simulate.log");
  const std::optional<ProcessStatus> status = simulate.waitFor(600);
  ASSERT_TRUE(status) << "a diverging run did not stop within 600 s";
  const std::string log = readWholeFile((dir / "simulate.log").string());
  const bool stopped = !status->succeeded();
  const bool clear = log.find("diverged") != std::string::npos &&
                     log.find(caseDir.string()) != std::string::npos &&
                     log.find("smaller time step") != std::string::npos;
  const bool noFile = !fs::exists(caseDir / "samples.h5");
  EXPECT_TRUE(stopped) << log;
  EXPECT_TRUE(clear) << log;
  EXPECT_TRUE(noFile) << "a data file was written from a diverged run";
  recordFault("solver diverges (negative viscosity)", 1, stopped && clear && noFile ? 1 : 0,
              noFile ? 0 : 1);
}

}  // namespace
}  // namespace perceptfoam
