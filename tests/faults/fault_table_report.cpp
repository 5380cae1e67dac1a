// faults.reset / faults.table: empties the fault table before the fault tests, and afterwards
// prints it as "fault | runs | survived | data lost" (rows of one fault summed), exiting 1 when a
// fault lost data or was not survived, was recorded with no runs, was skipped, or is not in the
// list of expected rows. With --expected FILE --labels a,b (the labels whose tests are built), a
// row of the list that is missing fails too when $PERCEPTFOAM_FAULT_TABLE_COMPLETE is 1 (set by
// tools/test.sh for a run of the whole suite; a subset of the tests leaves rows out and says so).
// See fault_table.hpp.
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "tests/faults/fault_table.hpp"

namespace {

struct Row {
  std::string fault;
  long runs = 0, survived = 0, dataLost = 0;
  std::vector<std::string> skipped;
};

struct Expected {
  std::vector<std::string> faults;  // of the built labels, in the list's order
  std::set<std::string> all;        // every fault the list names, whatever its label
};

// The expected rows (label TAB fault per line, # comments) of the labels in `labels` (a,b,c).
Expected readExpected(const std::string& path, const std::string& labels) {
  std::set<std::string> built;
  std::stringstream list(labels);
  for (std::string label; std::getline(list, label, ',');) built.insert(label);
  Expected expected;
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot read the expected fault rows");
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (line.empty() || line[0] == '#') continue;
    const auto tab = line.find('\t');
    if (tab == std::string::npos)
      throw std::runtime_error(path + ":" + std::to_string(number) + ": not 'label<TAB>fault'");
    const std::string fault = line.substr(tab + 1);
    expected.all.insert(fault);
    if (built.count(line.substr(0, tab))) expected.faults.push_back(fault);
  }
  return expected;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string path = perceptfoam::faultTablePath();
  std::string expectedPath, labels;
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--expected") expectedPath = argv[i + 1];
    if (std::string(argv[i]) == "--labels") labels = argv[i + 1];
  }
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

  // Rows that ran no injection, were skipped, are unknown to the list, or are missing from it.
  std::vector<std::string> problems;
  for (const Row& r : rows) {
    if (!r.skipped.empty())
      problems.push_back("skipped: " + r.fault);
    else if (r.runs == 0)
      problems.push_back("no runs: " + r.fault);
  }
  if (!expectedPath.empty()) {
    try {
      const Expected expected = readExpected(expectedPath, labels);
      const char* complete = std::getenv("PERCEPTFOAM_FAULT_TABLE_COMPLETE");
      const bool wholeSuite = complete && std::string(complete) == "1";
      for (const Row& r : rows)
        if (!expected.all.count(r.fault))
          problems.push_back("not in " + expectedPath + ": " + r.fault);
      int missing = 0;
      for (const std::string& fault : expected.faults) {
        if (index.count(fault)) continue;
        ++missing;
        if (wholeSuite) problems.push_back("missing (its test did not record it): " + fault);
      }
      if (missing && !wholeSuite)
        std::cout << "\n"
                  << missing << " expected rows not recorded: a subset of the tests ran "
                  << "(set PERCEPTFOAM_FAULT_TABLE_COMPLETE=1 to require every row)\n";
    } catch (const std::exception& e) {
      problems.push_back(e.what());
    }
  }
  for (const std::string& p : problems) std::cout << "  <-- FAILED: " << p << "\n";
  failed = failed || !problems.empty();
  std::cout << "\n"
            << (failed ? "FAILED: a fault lost data, was not survived, or has no valid row"
                       : "every expected fault was injected and survived, no data lost")
            << "\n";
  return failed ? 1 : 0;
}
