// Helpers shared by the driver's unit tests.
#pragma once

#include <ostream>
#include <string>

#include "driver/core/move_command.hpp"
#include "driver/core/numbers.hpp"

namespace perceptfoam {

// So that GoogleTest prints commands as [tStart, tEnd, yTarget] instead of raw bytes.
inline void PrintTo(const MoveCommand& c, std::ostream* out) {
  *out << "[" << formatNumber(c.tStart) << ", " << formatNumber(c.tEnd) << ", "
       << formatNumber(c.yTarget) << "]";
}

}  // namespace perceptfoam

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>

namespace perceptfoam {

// A fresh folder for one test, removed at the end of the test.
class TempFolder {
 public:
  TempFolder() {
    std::string pattern = ::testing::TempDir() + "/perceptfoam_test_XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = std::filesystem::canonical(pattern).string();
  }
  ~TempFolder() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempFolder(const TempFolder&) = delete;
  TempFolder& operator=(const TempFolder&) = delete;

  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

inline void writeText(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

inline std::string readText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace perceptfoam
