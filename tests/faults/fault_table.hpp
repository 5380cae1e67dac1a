// The fault table shared by every fault-injection test (tests/faults, tests/solver): each test
// appends one JSON line per fault it injected,
//
//   {"fault": "truncated rl checkpoint", "runs": 4, "survived": 4, "data_lost": 0}
//
// to the file named by $PERCEPTFOAM_FAULT_TABLE (default: fault-table.jsonl in the build folder,
// PERCEPTFOAM_FAULT_TABLE_DEFAULT). The ctest fixture `fault_table` empties it first (test
// faults.reset) and prints it last (test faults.table), failing when a fault lost data or was not
// survived. Link the INTERFACE target `fault_table` and add `FIXTURES_REQUIRED fault_table` to the
// tests that record.
//
//   runs      times the fault was injected
//   survived  runs after which the run ended as an undisturbed one would (or was refused with the
//             documented clear error, for faults that must be refused)
//   dataLost  runs that lost or silently changed a result, a checkpoint or a data file
#pragma once

#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

#ifndef PERCEPTFOAM_FAULT_TABLE_DEFAULT
#define PERCEPTFOAM_FAULT_TABLE_DEFAULT "fault-table.jsonl"
#endif

namespace perceptfoam {

inline std::string faultTablePath() {
  const char* path = std::getenv("PERCEPTFOAM_FAULT_TABLE");
  return path && *path ? std::string(path) : std::string(PERCEPTFOAM_FAULT_TABLE_DEFAULT);
}

inline std::string faultJsonString(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char code[8];
          std::snprintf(code, sizeof code, "\\u%04x", static_cast<unsigned>(c));
          out += code;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

// One line, appended with a single write() (O_APPEND): tests running side by side (ctest -j)
// do not interleave.
inline void appendFaultLine(const std::string& line) {
  const std::string path = faultTablePath();
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error(path + ": cannot open the fault table");
  const std::string text = line + "\n";
  const ssize_t n = ::write(fd, text.data(), text.size());
  ::close(fd);
  if (n != static_cast<ssize_t>(text.size()))
    throw std::runtime_error(path + ": cannot append to the fault table");
}

inline void recordFault(const std::string& fault, int runs, int survived, int dataLost) {
  appendFaultLine("{\"fault\": " + faultJsonString(fault) + ", \"runs\": " + std::to_string(runs) +
                  ", \"survived\": " + std::to_string(survived) +
                  ", \"data_lost\": " + std::to_string(dataLost) + "}");
}

// A fault that could not be injected here (e.g. no permission to mount a small file system): a row
// that says so instead of silently missing.
inline void recordFaultSkipped(const std::string& fault, const std::string& reason) {
  appendFaultLine("{\"fault\": " + faultJsonString(fault) +
                  ", \"skipped\": " + faultJsonString(reason) + "}");
}

}  // namespace perceptfoam
