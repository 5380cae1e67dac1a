// faults.reset / faults.table: empties the fault table before the fault tests, and afterwards
// prints it as "fault | runs | survived | data lost" (rows of one fault summed), exiting 1 when a
// fault lost data or was not survived. See fault_table.hpp.
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/faults/fault_table.hpp"

namespace {

struct Row {
  std::string fault;
  long runs = 0, survived = 0, dataLost = 0;
  std::vector<std::string> skipped;
};

}  // namespace

int main(int argc, char** argv) {
  const std::string path = perceptfoam::faultTablePath();
  if (argc > 1 && std::string(argv[1]) == "--reset") {
    std::ofstream out(path, std::ios::trunc);
    if (!out) {
      std::cerr << path << ": cannot create the fault table\n";
      return 1;
    }
    std::cout << "fault table " << path << " emptied\n";
    return 0;
  }

  std::vector<Row> rows;
  std::map<std::string, size_t> index;
  bool broken = false;
  std::ifstream in(path);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.empty()) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
      const std::string fault = j.at("fault").get<std::string>();
      if (!index.count(fault)) {
        index[fault] = rows.size();
        Row row;
        row.fault = fault;
        rows.push_back(row);
      }
      Row& row = rows[index[fault]];
      if (j.contains("skipped")) {
        row.skipped.push_back(j.at("skipped").get<std::string>());
      } else {
        row.runs += j.at("runs").get<long>();
        row.survived += j.at("survived").get<long>();
        row.dataLost += j.at("data_lost").get<long>();
      }
    } catch (const std::exception& e) {
      std::cerr << path << ":" << number << ": not a fault-table line (" << e.what() << ")\n";
      broken = true;
    }
  }

  size_t width = 5;
  for (const Row& r : rows) width = std::max(width, r.fault.size());
  std::cout << "fault table (" << path << ")\n\n";
  std::cout << "| " << std::left << std::setw(int(width)) << "fault"
            << " | runs | survived | data lost |\n";
  std::cout << "|" << std::string(width + 2, '-') << "|------|----------|-----------|\n";
  bool failed = broken;
  for (const Row& r : rows) {
    const bool ran = r.runs > 0 || r.skipped.empty();
    std::cout << "| " << std::left << std::setw(int(width)) << r.fault << " | ";
    if (ran) {
      std::cout << std::right << std::setw(4) << r.runs << " | " << std::setw(8) << r.survived
                << " | " << std::setw(9) << r.dataLost << " |";
    } else {
      std::cout << "   - |        - |         - |";
    }
    if (ran && (r.dataLost > 0 || r.survived < r.runs)) {
      std::cout << "  <-- FAILED";
      failed = true;
    }
    for (const std::string& s : r.skipped) std::cout << "  (skipped: " << s << ")";
    std::cout << "\n";
  }
  if (rows.empty()) std::cout << "(no faults recorded)\n";
  std::cout << "\n"
            << (failed ? "FAILED: a fault lost data or was not survived"
                       : "every injected fault survived, no data lost")
            << "\n";
  return failed ? 1 : 0;
}
