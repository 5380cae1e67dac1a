// The slurm executor end to end, on the real solver and a real single-node SLURM: a small data
// set made as one job array equals the local executor's; a two-environment RL run with one job
// per environment equals the local run, also when one environment's job is cancelled (scancel)
// mid-episode and the driver redoes that episode.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "driver/core/dataset.hpp"
#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/process.hpp"
#include "driver/stages/training_data.hpp"
#include "tests/faults/fault_table.hpp"

namespace perceptfoam {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::path(PERCEPTFOAM_TEST_WORK_DIR) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Runs the driver with `arguments` (a shell word list), waits, returns the status; output in LOG.
ProcessStatus runDriver(const std::string& arguments, const fs::path& log, double timeout = 900) {
  ChildProcess driver = ChildProcess::start(
      {"/bin/sh", "-c", std::string("exec '") + PERCEPTFOAM_DRIVER_EXECUTABLE + "' " + arguments},
      "", {}, log.string());
  const std::optional<ProcessStatus> status = driver.waitFor(timeout);
  return status ? *status : driver.terminate();
}

TEST(SlurmDataSet, AJobArrayGivesTheLocalExecutorsFiles) {
  const fs::path dir = freshDir("dataset");
  const std::string sets = " dataset --preset tiny --set test1 test4 --jobs 2 --out ";
  ASSERT_TRUE(runDriver(sets + (dir / "local").string(), dir / "local.log").succeeded())
      << tailOfFile((dir / "local.log").string(), 30);
  ASSERT_TRUE(runDriver(sets + (dir / "slurm").string() + " --executor slurm", dir / "slurm.log")
                  .succeeded())
      << tailOfFile((dir / "slurm.log").string(), 30);
  // Both sets were tasks of one array ("SLURM job <id>_0", "_1").
  const std::string log = readWholeFile((dir / "slurm.log").string());
  EXPECT_NE(log.find("test1: SLURM job "), std::string::npos) << log;
  EXPECT_NE(log.find("_1"), std::string::npos) << log;
  for (const char* set : {"test1", "test4"}) {
    const DataSet a = readDataSet((dir / "local" / (std::string(set) + ".h5")).string());
    const DataSet b = readDataSet((dir / "slurm" / (std::string(set) + ".h5")).string());
    ASSERT_EQ(a.size(), 50u) << set;
    EXPECT_EQ(a.time, b.time) << set;
    EXPECT_EQ(a.obstacleY, b.obstacleY) << set;
    EXPECT_EQ(a.agentCd, b.agentCd) << set;
    EXPECT_EQ(a.p, b.p) << set;
    EXPECT_EQ(b.manifest.at("executor").at("kind"), "slurm");
  }
}

// The SLURM job of the given name in the RUNNING state, if any.
std::optional<std::string> runningJob(const std::string& name) {
  const std::optional<std::string> out =
      captureOutput({"squeue", "-h", "-t", "RUNNING", "-n", name, "-o", "%i"}, 30);
  if (!out || out->find_first_of("0123456789") == std::string::npos) return std::nullopt;
  return out->substr(0, out->find_first_of("\n"));
}

TEST(SlurmRl, TwoEnvironmentJobsGiveTheLocalCurveAlsoAfterAScancel) {
  const fs::path dir = freshDir("rl");
  const std::string rl = " rl --preset tiny --encoder baseline --envs 2 --no-plot --out ";
  ASSERT_TRUE(runDriver(rl + (dir / "local").string(), dir / "local.log").succeeded())
      << tailOfFile((dir / "local.log").string(), 30);
  // The same run with one SLURM job per environment (the developed state is reused).
  for (const char* name : {"slurm", "cancelled"}) {
    fs::create_directories(dir / name);
    fs::copy(dir / "local" / "developed", dir / name / "developed", fs::copy_options::recursive);
  }
  ASSERT_TRUE(
      runDriver(rl + (dir / "slurm").string() + " --executor slurm", dir / "slurm.log").succeeded())
      << tailOfFile((dir / "slurm.log").string(), 30);

  // Once more, with environment 1's job cancelled a few seconds into the first episode.
  ChildProcess driver =
      ChildProcess::start({"/bin/sh", "-c",
                           std::string("exec '") + PERCEPTFOAM_DRIVER_EXECUTABLE + "' " + rl +
                               (dir / "cancelled").string() + " --executor slurm"},
                          "", {}, (dir / "cancelled.log").string());
  const Clock::time_point start = Clock::now();
  std::optional<std::string> job;
  while (!(job = runningJob("pf-env1")) &&
         std::chrono::duration<double>(Clock::now() - start).count() < 300)
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ASSERT_TRUE(job) << "no running job pf-env1 within 300 s";
  std::this_thread::sleep_for(std::chrono::seconds(3));
  ASSERT_TRUE(captureOutput({"scancel", *job}, 30)) << "scancel " << *job;
  const std::optional<ProcessStatus> status = driver.waitFor(900);
  ASSERT_TRUE(status && status->succeeded()) << tailOfFile((dir / "cancelled.log").string(), 40);

  const fs::path run = "baseline-seed0";
  const std::vector<json> events =
      readJsonLines((dir / "cancelled" / run / "events.jsonl").string());
  ASSERT_GE(events.size(), 1u) << "the cancelled episode was not redone";
  EXPECT_EQ(events.front().at("event"), "episode_redone");
  const std::vector<json> local = readJsonLines((dir / "local" / run / "log.jsonl").string());
  ASSERT_EQ(local.size(), 2u);  // the tiny preset's 2 episodes: one round of the 2 environments
  bool cancelledSame = true;
  for (const char* name : {"slurm", "cancelled"}) {
    const std::vector<json> other = readJsonLines((dir / name / run / "log.jsonl").string());
    if (std::string(name) == "cancelled") {
      cancelledSame = other.size() == local.size();
      for (size_t k = 0; cancelledSame && k < local.size(); ++k)
        cancelledSame = local[k].at("mean_cd") == other[k].at("mean_cd") &&
                        local[k].at("actions") == other[k].at("actions");
      recordFault("SLURM job cancelled mid-episode (scancel, rl)", 1, cancelledSame ? 1 : 0,
                  cancelledSame ? 0 : 1);
    }
    ASSERT_EQ(other.size(), local.size()) << name;
    for (size_t k = 0; k < local.size(); ++k) {
      EXPECT_EQ(local[k].at("mean_cd"), other[k].at("mean_cd")) << name << " line " << k;
      EXPECT_EQ(local[k].at("actions"), other[k].at("actions")) << name << " line " << k;
      EXPECT_EQ(local[k].at("policy_loss"), other[k].at("policy_loss")) << name << " line " << k;
    }
  }
  EXPECT_EQ(
      readJsonFile((dir / "slurm" / run / "manifest.json").string()).at("executor").at("kind"),
      "slurm");
}

}  // namespace
}  // namespace perceptfoam
