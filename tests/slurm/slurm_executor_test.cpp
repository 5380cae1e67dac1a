// The slurm executor against a real single-node SLURM (tools/slurm-local.sh, started by the
// ctest fixture slurm.start): exit codes, job arrays, cancellation by the driver and from
// outside, a job that vanishes without its exit status, the queue timeout.
#include <gtest/gtest.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <thread>

#include "driver/core/executor.hpp"
#include "driver/core/file_util.hpp"

namespace perceptfoam {
namespace {
namespace fs = std::filesystem;

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::path(PERCEPTFOAM_TEST_WORK_DIR) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

ExecutorConfig slurm() {
  ExecutorConfig c;
  c.kind = "slurm";
  c.pollInterval = 0.2;
  return c;
}

// The state file the job script writes first, once it runs on a node.
void waitUntilStarted(SolverJob& job) {
  for (int i = 0; i < 600 && !job.started(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(job.started()) << job.describe() << " did not start within 60 s";
}

TEST(SlurmExecutor, RunsTheCommandAsABatchJobAndReportsItsExitCode) {
  const fs::path dir = freshDir("exit");
  const std::unique_ptr<SolverJob> job =
      makeExecutor(slurm())->start({dir, "pwd; echo $SLURM_JOB_ID; exit 3", dir / "log", "exit"});
  EXPECT_NE(job->describe().find("SLURM job "), std::string::npos);
  const std::optional<ProcessStatus> status = job->waitFor(120);
  ASSERT_TRUE(status) << job->describe() << " still running after 120 s";
  EXPECT_EQ(status->state, ProcessStatus::State::Exited);
  EXPECT_EQ(status->code, 3);
  EXPECT_TRUE(job->started());
  const std::string log = readWholeFile((dir / "log").string());
  EXPECT_NE(log.find(fs::canonical(dir).string()), std::string::npos) << log;
}

TEST(SlurmExecutor, StartAllIsOneJobArray) {
  const fs::path dir = freshDir("array");
  std::vector<JobSpec> specs;
  for (int i = 0; i < 3; ++i) {
    const fs::path d = dir / ("case" + std::to_string(i));
    fs::create_directories(d);
    specs.push_back(
        {d, "echo task $SLURM_ARRAY_TASK_ID; exit " + std::to_string(i), d / "log", "array"});
  }
  const std::vector<std::unique_ptr<SolverJob>> jobs = makeExecutor(slurm())->startAll(specs);
  ASSERT_EQ(jobs.size(), 3u);
  const std::string id0 = jobs[0]->describe();
  for (int i = 0; i < 3; ++i) {
    // One array: job ids "<id>_0", "<id>_1", ...
    EXPECT_EQ(jobs[size_t(i)]->describe(), id0.substr(0, id0.rfind('_')) + "_" + std::to_string(i));
    const std::optional<ProcessStatus> status = jobs[size_t(i)]->waitFor(120);
    ASSERT_TRUE(status);
    EXPECT_EQ(status->code, i);
    EXPECT_NE(readWholeFile((specs[size_t(i)].logPath).string()).find("task " + std::to_string(i)),
              std::string::npos);
  }
}

TEST(SlurmExecutor, TerminateCancelsTheJob) {
  const fs::path dir = freshDir("terminate");
  const std::unique_ptr<SolverJob> job =
      makeExecutor(slurm())->start({dir, "sleep 300", dir / "log", "terminate"});
  waitUntilStarted(*job);
  const ProcessStatus status = job->terminate(5.0);
  EXPECT_EQ(status.state, ProcessStatus::State::Killed);
  EXPECT_NE(status.describe().find("cancelled"), std::string::npos) << status.describe();
}

TEST(SlurmExecutor, AJobCancelledFromOutsideIsSeenAsEnded) {
  const fs::path dir = freshDir("scancel");
  const std::unique_ptr<SolverJob> job =
      makeExecutor(slurm())->start({dir, "sleep 300", dir / "log", "scancel"});
  waitUntilStarted(*job);
  const std::string id = job->describe().substr(std::string("SLURM job ").size());
  ASSERT_EQ(std::system(("scancel " + id).c_str()), 0);
  const std::optional<ProcessStatus> status = job->waitFor(60);
  ASSERT_TRUE(status) << "a cancelled job still counts as running";
  // SIGTERM reaches the solver and the job script together: either may act first.
  EXPECT_EQ(status->state, ProcessStatus::State::Killed) << status->describe();
  EXPECT_TRUE(status->code == SIGTERM || status->describe().find("cancelled") != std::string::npos)
      << status->describe();
}

TEST(SlurmExecutor, AJobThatVanishesWithoutItsExitStatusIsFoundThroughSqueue) {
  const fs::path dir = freshDir("vanish");
  // The command SIGKILLs the job script that runs it (its parent), as a lost node would: nothing
  // writes the exit status, and the job is gone from the queue.
  const std::unique_ptr<SolverJob> job =
      makeExecutor(slurm())->start({dir, "kill -9 $PPID; sleep 300", dir / "log", "vanish"});
  const std::optional<ProcessStatus> status = job->waitFor(120);
  ASSERT_TRUE(status) << "a vanished job still counts as running";
  EXPECT_FALSE(status->succeeded());
  EXPECT_FALSE(fs::exists(dir / ".slurm") && [&] {
    for (const fs::directory_entry& e : fs::directory_iterator(dir / ".slurm"))
      if (e.path().extension() == ".rc") return true;
    return false;
  }()) << "the job script wrote an exit status after all";
  EXPECT_NE(status->describe().find("ended without an exit status"), std::string::npos)
      << status->describe();
}

TEST(SlurmExecutor, AJobPendingLongerThanTheQueueTimeoutIsCancelled) {
  const fs::path dir = freshDir("queue");
  ExecutorConfig c = slurm();
  c.queueTimeout = 2;
  c.sbatchArgs = {"--begin=now+1hour"};  // held in the queue
  const std::unique_ptr<SolverJob> job =
      makeExecutor(c)->start({dir, "exit 0", dir / "log", "queue"});
  EXPECT_FALSE(job->started());
  const std::optional<ProcessStatus> status = job->waitFor(30);
  ASSERT_TRUE(status);
  EXPECT_FALSE(status->succeeded());
  EXPECT_NE(status->describe().find("queueTimeout"), std::string::npos) << status->describe();
  EXPECT_FALSE(job->started());
}

TEST(SlurmExecutor, AFailedSubmissionSaysWhy) {
  const fs::path dir = freshDir("badpartition");
  ExecutorConfig c = slurm();
  c.partition = "no-such-partition";
  try {
    makeExecutor(c)->start({dir, "exit 0", dir / "log", "bad"});
    FAIL() << "sbatch accepted a partition that does not exist";
  } catch (const ProcessError& e) {
    EXPECT_NE(std::string(e.what()).find("sbatch"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("partition"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace perceptfoam
