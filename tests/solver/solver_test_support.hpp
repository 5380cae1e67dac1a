// Helpers of the real-solver tests: each test writes a small case (preset "small", a few time
// units) into its own folder under the build tree and runs the real overPimpleDyMFoam on it.
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <thread>

#include "driver/fluid/case_config.hpp"
#include "driver/fluid/case_writer.hpp"

namespace perceptfoam::testing {

// A fresh, empty folder for this test: <build>/solver-tests/<suite>.<test>.
inline std::filesystem::path testCaseDir() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path dir = std::filesystem::path(PERCEPTFOAM_TEST_WORK_DIR) /
                                    (std::string(info->test_suite_name()) + "." + info->name());
  std::filesystem::remove_all(dir);
  return dir;
}

// A config from JSON text (fields not given keep their defaults).
inline CaseConfig configFrom(const std::string& jsonText) {
  return parseCaseConfig(nlohmann::json::parse(jsonText), "<test config>");
}

inline std::filesystem::path writeTestCase(const CaseConfig& config) {
  const std::filesystem::path dir = testCaseDir();
  writeCase(config, dir, defaultCaseWriterOptions());
  return dir;
}

// The overPimpleDyMFoam process running in `caseDir`, if any (found through /proc).
inline std::optional<int> solverIn(const std::filesystem::path& caseDir) {
  namespace fs = std::filesystem;
  for (const fs::directory_entry& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream comm(entry.path() / "comm");
    std::string command;
    std::getline(comm, command);
    if (command.rfind("overPimpleDyMFo", 0) != 0) continue;
    std::error_code error;
    const fs::path cwd = fs::read_symlink(entry.path() / "cwd", error);
    if (!error && fs::equivalent(cwd, caseDir, error)) return std::stoi(name);
  }
  return std::nullopt;
}

// Polls `done` every 100 ms; fails the test (naming `what`) when `seconds` pass first. Waits are
// for events (a process gone, a file grown), with limits a loaded machine meets.
template <typename Predicate>
void waitUntil(Predicate done, double seconds, const std::string& what) {
  const auto start = std::chrono::steady_clock::now();
  while (!done()) {
    ASSERT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
              seconds)
        << "timed out waiting for " << what;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

}  // namespace perceptfoam::testing
