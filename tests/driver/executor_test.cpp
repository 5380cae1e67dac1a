// The executor interface with the local executor, and the executor section's parser (the slurm
// executor needs a cluster: tests/slurm).
#include "driver/core/executor.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "driver/core/file_util.hpp"
#include "driver/fluid/case_config.hpp"

namespace perceptfoam {
namespace {
namespace fs = std::filesystem;

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("perceptfoam_executor_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(LocalExecutor, RunsTheCommandInItsFolderAndReportsTheExitCode) {
  const fs::path dir = freshDir("local");
  const std::unique_ptr<Executor> executor = makeExecutor(ExecutorConfig{});
  const std::unique_ptr<SolverJob> job =
      executor->start({dir, "pwd; echo to-stderr >&2; exit 3", dir / "log.run", "t"});
  EXPECT_TRUE(job->started());
  EXPECT_GT(job->pid(), 0);
  const std::optional<ProcessStatus> status = job->waitFor(30);
  ASSERT_TRUE(status);
  EXPECT_EQ(status->state, ProcessStatus::State::Exited);
  EXPECT_EQ(status->code, 3);
  const std::string log = readWholeFile((dir / "log.run").string());
  EXPECT_NE(log.find(fs::canonical(dir).string()), std::string::npos) << log;
  EXPECT_NE(log.find("to-stderr"), std::string::npos) << log;
}

TEST(LocalExecutor, TerminateStopsARunningJob) {
  const fs::path dir = freshDir("terminate");
  const std::unique_ptr<SolverJob> job =
      makeExecutor(ExecutorConfig{})->start({dir, "sleep 30", dir / "log", "t"});
  EXPECT_FALSE(job->waitFor(0.2));
  const ProcessStatus status = job->terminate(2.0);
  EXPECT_EQ(status.state, ProcessStatus::State::Killed);
  EXPECT_FALSE(job->poll().running());
}

TEST(LocalExecutor, StartAllStartsEverySpec) {
  const fs::path dir = freshDir("all");
  std::vector<JobSpec> specs;
  for (int i = 0; i < 3; ++i)
    specs.push_back({dir, "exit " + std::to_string(i), dir / ("log" + std::to_string(i)), "t"});
  const std::vector<std::unique_ptr<SolverJob>> jobs =
      makeExecutor(ExecutorConfig{})->startAll(specs);
  ASSERT_EQ(jobs.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(jobs[size_t(i)]->waitFor(30)->code, i);
}

TEST(ExecutorConfig, ParsesEveryFieldAndRoundTrips) {
  const nlohmann::json j = {{"kind", "slurm"},           {"partition", "cfd"},
                            {"timeLimit", "01:00:00"},   {"coresPerJob", 2},
                            {"sbatchArgs", {"--qos=x"}}, {"pollInterval", 0.5},
                            {"queueTimeout", 60},        {"maxParallel", 4}};
  const ExecutorConfig c = parseExecutorConfig(j, "exec.json");
  EXPECT_EQ(c.kind, "slurm");
  EXPECT_EQ(c.partition, "cfd");
  EXPECT_EQ(c.coresPerJob, 2);
  EXPECT_EQ(c.maxParallel, 4);
  EXPECT_EQ(toJson(c), j);
}

TEST(ExecutorConfig, BadValuesNameTheSourceFieldAndRange) {
  auto message = [](const nlohmann::json& j) {
    try {
      parseExecutorConfig(j, "exec.json");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message({{"kind", "pbs"}})
                .find("exec.json: field 'kind' = \"pbs\" is not allowed (one of: local, slurm)"),
            std::string::npos);
  EXPECT_NE(message({{"coresPerJob", 0}})
                .find("exec.json: field 'coresPerJob' = 0 is out of range [1, 1024]"),
            std::string::npos);
  EXPECT_NE(message({{"pollInterval", -1}}).find("[0.05, 600]"), std::string::npos);
  EXPECT_NE(message({{"partiton", "x"}}).find("unknown field 'partiton'"), std::string::npos);
  EXPECT_NE(message({{"sbatchArgs", "--qos=x"}}).find("list of strings"), std::string::npos);
}

TEST(ExecutorConfig, CommandLineOptionIsAKindOrAFile) {
  EXPECT_EQ(executorFromOption("local").kind, "local");
  EXPECT_EQ(executorFromOption("slurm").kind, "slurm");
  const fs::path dir = freshDir("option");
  writeFileAtomically((dir / "e.json").string(), R"({"kind": "slurm", "partition": "p"})");
  EXPECT_EQ(executorFromOption((dir / "e.json").string()).partition, "p");
  EXPECT_THROW(executorFromOption("pbs"), ConfigError);
  writeFileAtomically((dir / "bad.json").string(), "{ not json");
  EXPECT_THROW(executorFromOption((dir / "bad.json").string()), ConfigError);
}

}  // namespace
}  // namespace perceptfoam
