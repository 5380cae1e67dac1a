// Helpers of the real-solver tests: each test writes a small case (preset "small", a few time
// units) into its own folder under the build tree and runs the real overPimpleDyMFoam on it.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "driver/case_writer.hpp"
#include "driver/config.hpp"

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

}  // namespace perceptfoam::testing
