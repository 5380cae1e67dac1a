// `driver rl --preset tiny` on the real solver: two episodes of two 1-unit moves after 2 units of
// developed flow. One run goes through undisturbed; a second, with the same seed, has its solver
// killed in the first episode (the driver must redo the episode from the saved state, and say
// so) and is itself killed (SIGKILL) in the second episode, then resumed with --resume. The two
// learning curves must be identical: every episode starts from a saved solver state, so a redo
// or a resume continues from the very same files.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <thread>

#include "driver/core/manifest.hpp"
#include "driver/core/process.hpp"
#include "driver/core/sample_file.hpp"
#include "driver/stages/training_data.hpp"
#include "solver_test_support.hpp"
#include "tests/driver/test_util.hpp"
#include "tests/faults/fault_table.hpp"

namespace perceptfoam {
namespace {

using testing::solverIn;
using testing::waitUntil;

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

ChildProcess startRl(const fs::path& out, const std::string& extra) {
  return ChildProcess::start(
      {"/bin/sh", "-c",
       std::string("exec '") + PERCEPTFOAM_DRIVER_EXECUTABLE +
           "' rl --preset tiny --encoder baseline --no-plot --out '" + out.string() + "' " + extra},
      out.parent_path().string(), {}, (out.string() + ".log"));
}

size_t lines(const fs::path& file) { return readJsonLines(file.string()).size(); }

// A PNG with a real plot in it: more than 20 kB and pixel values spread over the range.
void expectARealPicture(const fs::path& png) {
  const std::optional<std::string> spread =
      captureOutput({"/usr/bin/python3", "-c",
                     "import sys, matplotlib.image as m; print(float(m.imread(sys.argv[1]).std()))",
                     png.string()},
                    60);
  ASSERT_TRUE(spread.has_value()) << png;
  EXPECT_GT(std::stod(*spread), 0.05) << png;
  EXPECT_GT(fs::file_size(png), 20000u) << png;
}

TEST(RlTiny, SolverCrashRedoAndKilledDriverResumeGiveTheUninterruptedCurve) {
  const fs::path dir = testing::testCaseDir();
  fs::create_directories(dir);
  const fs::path whole = dir / "whole", part = dir / "part";

  ChildProcess reference = startRl(whole, "");
  const ProcessStatus done = *reference.waitFor(900);
  ASSERT_TRUE(done.succeeded()) << tailOfFile(whole.string() + ".log", 30);
  const fs::path run = "baseline-seed0";
  ASSERT_EQ(lines(whole / run / "log.jsonl"), 2u);
  const json manifest = readJsonFile((whole / run / "manifest.json").string());
  EXPECT_EQ(manifest.at("encoder"), "baseline");
  EXPECT_TRUE(manifest.contains("git"));
  EXPECT_TRUE(fs::exists(whole / run / "checkpoint.json"));
  EXPECT_TRUE(fs::exists(whole / run / "policy.json"));
  for (const json& line : readJsonLines((whole / run / "log.jsonl").string())) {
    const double cd = line.at("mean_cd").get<double>();
    // t 2-6 after the impulsive start, the wake not yet shielding the agent: measured 1.42 and
    // 1.29 (the developed flow's physics: the Shedding test).
    EXPECT_GT(cd, 1.0) << line.dump();
    EXPECT_LT(cd, 1.8) << line.dump();
    EXPECT_EQ(line.at("actions").size(), 2u);
    for (const json& a : line.at("actions"))  // every move crosses the centreline
      EXPECT_LE(a.at("y_from").get<double>() * a.at("y_target").get<double>(), 0.0);
  }

  // The flow at the end of the first and the last episode is kept for the figures.
  for (const char* episode : {"episode1", "episode2"}) {
    const fs::path snapshot = whole / run / "snapshots" / episode;
    const json taps = readJsonFile((snapshot / "taps.json").string());
    EXPECT_EQ(taps.at("frames").size(), 10u);  // the tiny preset's window
    const std::string time = std::string(episode) == "episode1" ? "4" : "6";
    EXPECT_TRUE(fs::exists(snapshot / time / "U")) << snapshot;
    EXPECT_TRUE(fs::exists(snapshot / "constant" / "polyMesh" / "owner")) << snapshot;
  }

  // The same run, disturbed. It reuses the developed state (made once per output folder).
  fs::create_directories(part);
  fs::copy(whole / "developed", part / "developed", fs::copy_options::recursive);
  ChildProcess disturbed = startRl(part, "");
  const fs::path env0 = part / run / "env0";
  // Each fault lands once the solver is inside a move (it has sampled past the episode's start),
  // not after a fixed sleep: on a loaded machine a sleep can end before the solver starts.
  const auto sampledPast = [&](double time) {
    try {
      const MergedSamples merged =
          readMergedSamples((env0 / "postProcessing" / "agentTaps").string());
      return !merged.samples.empty() && merged.samples.back().time > time;
    } catch (const std::exception&) {
      return false;  // no samples yet, or a line being written
    }
  };
  const json developed = readJsonFile((part / "developed" / "developed.json").string());
  const double start = developed.at("time").get<double>();
  waitUntil([&] { return solverIn(env0).has_value() && sampledPast(start + 0.2); }, 300,
            "the first episode's solver inside its first move");
  const std::optional<int> first = solverIn(env0);
  ASSERT_TRUE(first.has_value()) << "no solver to kill";
  ::kill(*first, SIGKILL);
  waitUntil([&] { return lines(part / run / "log.jsonl") == 1; }, 600, "episode 1");
  const double episode1End =
      readJsonLines((part / run / "log.jsonl").string()).at(0).at("t_end").get<double>();
  waitUntil([&] { return solverIn(env0).has_value() && sampledPast(episode1End + 0.2); }, 300,
            "the second episode's solver inside its first move");
  disturbed.signalGroup(SIGKILL);
  EXPECT_FALSE(disturbed.waitFor(30)->succeeded());
  // PR_SET_PDEATHSIG: the killed driver's solver goes with it.
  waitUntil([&] { return !solverIn(env0).has_value(); }, 30, "the orphaned solver to end");
  EXPECT_EQ(lines(part / run / "log.jsonl"), 1u);

  ChildProcess resumed = startRl(part, "--resume");
  ASSERT_TRUE(resumed.waitFor(900)->succeeded()) << tailOfFile(part.string() + ".log", 30);
  const std::vector<json> events = readJsonLines((part / run / "events.jsonl").string());
  ASSERT_GE(events.size(), 1u);
  EXPECT_EQ(events.front().at("event"), "episode_redone");
  EXPECT_EQ(events.front().at("episode"), 1);

  const std::vector<json> a = readJsonLines((whole / run / "log.jsonl").string());
  const std::vector<json> b = readJsonLines((part / run / "log.jsonl").string());
  ASSERT_EQ(b.size(), a.size());
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].at("mean_cd"), b[k].at("mean_cd")) << "episode " << k + 1;
    EXPECT_EQ(a[k].at("rewards"), b[k].at("rewards")) << "episode " << k + 1;
    EXPECT_EQ(a[k].at("actions"), b[k].at("actions")) << "episode " << k + 1;
    EXPECT_EQ(a[k].at("policy_loss"), b[k].at("policy_loss")) << "episode " << k + 1;
  }
  EXPECT_EQ(readJsonFile((whole / run / "policy.json").string()),
            readJsonFile((part / run / "policy.json").string()));
  bool same = b.size() == a.size() && readJsonFile((whole / run / "policy.json").string()) ==
                                          readJsonFile((part / run / "policy.json").string());
  for (size_t k = 0; same && k < a.size(); ++k)
    same = a[k].at("mean_cd") == b[k].at("mean_cd") && a[k].at("actions") == b[k].at("actions");
  recordFault("solver SIGKILL mid-move (rl episode redone)", 1, same ? 1 : 0, same ? 0 : 1);
  recordFault("driver SIGKILL mid-training (rl --resume)", 1, same ? 1 : 0, same ? 0 : 1);

  // The figures of the run (learning curve, trajectories, vorticity + surface pressure of the
  // snapshots through OpenFOAM's postProcess) are real pictures, not empty canvases.
  const std::string script = std::string(PERCEPTFOAM_SOURCE_DIR) + "/tools/plot_rl.py";
  ASSERT_TRUE(captureOutput({"/usr/bin/python3", script, whole.string()}, 300).has_value())
      << "tools/plot_rl.py failed";
  for (const char* png : {"rl.png", "trajectories.png", "snapshots.png"})
    expectARealPicture(whole / png);

  // The gallery command on the same folders: the RL figures, and the vorticity of a data-set case
  // (here the developed-flow case stands in for test4) drawn mesh by mesh by plot_flow.py, and its
  // overset mesh.
  fs::create_directories(dir / "datasets");
  fs::create_directory_symlink(whole / "developed" / "case", dir / "datasets" / "test4");
  const fs::path gallery = dir / "gallery";
  ASSERT_TRUE(captureOutput({"/usr/bin/python3",
                             std::string(PERCEPTFOAM_SOURCE_DIR) + "/tools/make_figures.py",
                             "--out", gallery.string(), "--rl", whole.string(), "--datasets",
                             (dir / "datasets").string()},
                            300)
                  .has_value())
      << "tools/make_figures.py failed";
  const std::string readme = readText((gallery / "README.md").string());
  for (const char* png : {"flow_fixed.png", "mesh_two_cylinders.png", "rl_curves.png",
                          "rl_trajectories.png", "rl_snapshots.png"}) {
    EXPECT_NE(readme.find(std::string("](") + png + ")"), std::string::npos) << png << "\n"
                                                                             << readme;
    expectARealPicture(gallery / png);
  }
  // What the folders cannot give is listed as missing, not drawn empty.
  EXPECT_NE(readme.find("`flow_oscillating.png`"), std::string::npos) << readme;
}

}  // namespace
}  // namespace perceptfoam
