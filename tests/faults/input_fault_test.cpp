// Bad input: malformed lines in the agent command file (error naming the file and the line, the
// file left as it was), and every config field of rl, pretrain and perceive set outside its range
// (error naming the file, the field and the range, as `--help-config` prints it).
#include <gtest/gtest.h>

#include <regex>
#include <sstream>

#include "driver/core/command_file.hpp"
#include "driver/core/numbers.hpp"
#include "driver/stages/perceive.hpp"
#include "driver/stages/pretrain.hpp"
#include "driver/stages/rl.hpp"
#include "driver/stages/training_data.hpp"
#include "tests/faults/fault_util.hpp"
#include "tests/faults/stages.hpp"

namespace perceptfoam {
namespace {

using namespace faults;

const std::string kHeader = "# perceptfoam motion commands v1\n# seq  tStart  tEnd  yTarget\n";

// ---- The agent command file ----

TEST(CommandFileFaults, MalformedLinesNameFileAndLineAndLeaveTheFileAsItWas) {
  TempFolder dir;
  // Two good commands (lines 3, 4), the bad line (line 5), one more good command after it.
  const std::vector<std::string> bad = {
      "2  10  12",                             // a field missing
      "2  10  12  0.5  9",                     // a field too many
      "2  ten  12  0.5",                       // not a number
      "2  10  12  0.5x",                       // trailing junk
      "two  10  12  0.5",                      // seq not an integer
      "-2  10  12  0.5",                       // negative seq
      "3  10  12  0.5",                        // seq gap
      "1  10  12  0.5",                        // seq repeated
      "2  nan  12  0.5",                       // not finite
      "2  10  inf  0.5",                       // not finite
      "2  12  10  0.5",                        // tEnd before tStart
      "2  10  10  0.5",                        // zero duration
      "2  9  12  0.5",                         // overlaps the previous move
      "2  10  12  1.5",                        // outside [-1, 1]
      "2  10  12  -7",                         // outside [-1, 1]
      "2\t10\t12\t0.5\t\x01",                  // a control character as a field
      std::string("2  10  \xff\xfe  0.5"),     // bytes that are no number
      "2  10  12  " + std::string(5000, '9'),  // a huge number (inf)
  };
  int runs = 0, survived = 0, lost = 0;
  for (const std::string& line : bad) {
    SCOPED_TRACE(line.substr(0, 40));
    const std::string path = dir.file("agent-" + std::to_string(runs) + ".txt");
    const std::string text = kHeader + "0  0  5  0.5\n1  5  10  -0.5\n" + line + "\n3  12  14  0\n";
    writeText(path, text);
    ++runs;
    const std::string parse = errorOf([&] { parseCommandFile(path); });
    const std::string reopen = errorOf([&] { CommandFileWriter writer(path); });
    const std::string cut = errorOf([&] { truncateCommandFile(path, 5); });
    const bool named = parse.rfind(path + ":5: ", 0) == 0 && reopen == parse && cut == parse;
    EXPECT_TRUE(named) << parse << " | " << reopen << " | " << cut;
    const bool unchanged = readText(path) == text;
    EXPECT_TRUE(unchanged);
    survived += named && unchanged;
    lost += !unchanged;
  }
  recordFault("malformed line in the agent command file (18 kinds)", runs, survived, lost);
}

// A writer that died mid-line: the partial line is ignored, cut, and the sequence goes on.
TEST(CommandFileFaults, PartialLastLineOfADeadWriterIsCutAndTheFileContinues) {
  TempFolder dir;
  const std::string path = dir.file("agent.txt");
  writeText(path, kHeader + "0  0  5  0.5\n1  5  10  -0");
  const bool ignored = parseCommandFile(path).size() == 1;
  {
    CommandFileWriter writer(path);
    writer.append(MoveCommand{5, 10, -0.25});
  }
  const std::vector<MoveCommand> commands = parseCommandFile(path);
  const bool continued = commands.size() == 2 && commands[1].yTarget == -0.25 &&
                         readText(path) == kHeader + "0  0  5  0.5\n1  5  10  -0.25\n";
  EXPECT_TRUE(ignored);
  EXPECT_TRUE(continued) << readText(path);
  recordFault("partial last command line (writer killed)", 1, ignored && continued ? 1 : 0,
              continued ? 0 : 1);
}

// ---- Config values out of range ----

// One row of a --help-config table: "name (default D; ALLOWED)".
struct FieldRow {
  std::string name, defaultText, allowed;
};

std::vector<FieldRow> fieldRows(const std::string& table) {
  std::vector<FieldRow> rows;
  const std::regex row(R"(^(\S+) \(default (.*); (.*)\)$)");
  std::istringstream in(table);
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_match(line, m, row)) rows.push_back({m[1], m[2], m[3]});
  }
  return rows;
}

// A value outside the field's allowed range and the exact error it must give (after "<file>: ").
struct BadValue {
  json value;
  std::string message;
};

std::vector<BadValue> badValues(const FieldRow& f) {
  std::vector<BadValue> out;
  const std::string prefix = "field '" + f.name + "'";
  const auto outOfRange = [&](double v, bool integer, const std::string& name) {
    out.push_back({integer ? json(static_cast<long long>(v)) : json(v),
                   "field '" + name + "' = " + formatNumber(v) + " is out of range " + f.allowed});
  };
  const bool integer = f.defaultText.find_first_of(".e") == std::string::npos;
  std::smatch m;
  const std::regex interval(R"(^([\[(])(\S+), (\S+)([\])])$)");
  const std::regex half(R"(^(>|>=|<|<=) (\S+)$)");
  const std::regex list(R"(^integers, each in ([\[(])(\S+), (\S+)([\])])$)");
  if (f.allowed == "true or false") {
    out.push_back({"yes", prefix + " must be true or false"});
  } else if (f.allowed == "any text") {
    out.push_back({5, prefix + " must be a string"});
  } else if (f.allowed == "integer >= 0") {
    out.push_back({-1, prefix + " = -1 is out of range (integer >= 0)"});
    out.push_back({0.5, prefix + " must be an integer"});
  } else if (f.allowed.rfind("one of: ", 0) == 0) {
    out.push_back({"bogus", prefix + " = \"bogus\" is not allowed (" + f.allowed + ")"});
  } else if (std::regex_match(f.allowed, m, list)) {
    const double lo = std::stod(m[2]), hi = std::stod(m[3]);
    const std::string range = m[1].str() + m[2].str() + ", " + m[3].str() + m[4].str();
    out.push_back(
        {json::array({static_cast<long long>(hi + 1)}),
         "field '" + f.name + "[0]' = " + formatNumber(hi + 1) + " is out of range " + range});
    out.push_back(
        {json::array({static_cast<long long>(lo - 1)}),
         "field '" + f.name + "[0]' = " + formatNumber(lo - 1) + " is out of range " + range});
  } else if (std::regex_match(f.allowed, m, interval)) {
    const double lo = std::stod(m[2]), hi = std::stod(m[3]);
    outOfRange(m[1] == "(" ? lo : lo - 1, integer, f.name);
    outOfRange(m[4] == ")" ? hi : hi + 1, integer, f.name);
    if (integer)
      out.push_back({lo + 0.5, prefix + " must be an integer"});
    else
      out.push_back({"1", prefix + " must be a number"});
  } else if (std::regex_match(f.allowed, m, half)) {
    const double bound = std::stod(m[2]);
    const std::string op = m[1];
    outOfRange(op == ">" || op == "<=" ? bound
               : op == ">="            ? bound - 1
                                       : bound + 1,
               integer, f.name);
  } else {
    ADD_FAILURE() << "no bad value for " << f.name << " (" << f.allowed << ")";
  }
  return out;
}

struct ConfigKind {
  std::string name, table;
  std::function<void(const std::string& path)> parse;
};

TEST(ConfigFaults, EveryFieldOutOfRangeNamesFileFieldAndRange) {
  TempFolder dir;
  const std::vector<ConfigKind> kinds = {
      {"rl", rlConfigSchema().helpText(),
       [](const std::string& path) { rlConfigSchema().load(path, rlPreset("reduced")); }},
      {"pretrain", pretrainConfigSchema().helpText(),
       [](const std::string& path) { loadPretrainConfig(path); }},
      {"perceive", perceiveConfigSchema().helpText(),
       [](const std::string& path) { loadPerceiveConfig(path); }},
  };
  int runs = 0, survived = 0, lost = 0, fields = 0;
  for (const ConfigKind& kind : kinds) {
    const std::vector<FieldRow> rows = fieldRows(kind.table);
    EXPECT_GE(rows.size(), 15u) << kind.table;
    fields += int(rows.size());
    for (const FieldRow& row : rows) {
      for (const BadValue& bad : badValues(row)) {
        SCOPED_TRACE(kind.name + " " + row.name + " = " + bad.value.dump());
        const std::string path = dir.file(kind.name + "-" + std::to_string(runs) + ".json");
        // A dotted name is a nested field: {"reference": {"holdTime": value}}.
        json value = bad.value;
        std::string name = row.name;
        for (size_t dot = name.rfind('.'); dot != std::string::npos; dot = name.rfind('.')) {
          value = json{{name.substr(dot + 1), value}};
          name = name.substr(0, dot);
        }
        writeJson(path, {{name, value}});
        const std::string written = readText(path);
        ++runs;
        const std::string error = errorOf([&] { kind.parse(path); });
        EXPECT_EQ(error, path + ": " + bad.message);
        const bool kept = readText(path) == written;  // the user's file is never rewritten
        EXPECT_TRUE(kept);
        survived += error == path + ": " + bad.message && kept;
        lost += !kept;
      }
    }
  }
  std::cout << "config: " << fields << " fields, " << runs << " bad values" << std::endl;
  recordFault("config value outside its range (every rl/pretrain/perceive field)", runs, survived,
              lost);
}

// The same refusals from cases written out here, with the constraints they stand for stated
// independently of the parsers' field tables (which the test above reads its bad values from):
// a discount is in [0, 1], a clip range and a learning rate are positive, a speed range is
// ordered, a batch splits into whole runs, a horizon and a head are at least 1, a validation slice
// leaves data to train on, a label cannot lie after the window, booleans are true or false.
TEST(ConfigFaults, HandWrittenBadValuesAreRefusedWithTheirMessages) {
  TempFolder dir;
  struct Case {
    std::string stage;
    json config;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"rl", {{"gamma", 1.5}}, "field 'gamma' = 1.5 is out of range [0, 1]"},
      {"rl", {{"actionsPerEpisode", 0}}, "field 'actionsPerEpisode' = 0 is out of range [1, 1000]"},
      {"rl", {{"clip", 0}}, "field 'clip' = 0 is out of range [0.01, 1]"},
      {"rl", {{"policyLr", "fast"}}, "field 'policyLr' must be a number"},
      {"rl",
       {{"velMin", 0.5}, {"velMax", 0.4}},
       "field 'velMin' = 0.5 must not exceed 'velMax' = 0.4"},
      {"rl", {{"posMax", 1.5}}, "field 'posMax' = 1.5 is out of range [0.01, 1]"},
      {"rl",
       {{"reward", "speed"}},
       "field 'reward' = \"speed\" is not allowed (one of: drag, drag_power, station_keeping, "
       "lift_fluctuation, harvest)"},
      {"rl", {{"reference", {{"lag", "late"}}}}, "field 'reference.lag' must be a number"},
      {"rl",
       {{"obstacleMode", "sinusoid"}},
       "field 'obstacleMode' = \"sinusoid\" is not allowed (one of: fixed, random)"},
      {"pretrain",
       {{"batchSize", 10}, {"chunks", 4}},
       "field 'batchSize' = 10 must be a multiple of 'chunks' = 4"},
      {"pretrain",
       {{"warmupSteps", 100}, {"steps", 50}},
       "field 'warmupSteps' = 100 must be less than 'steps' = 50"},
      {"pretrain", {{"horizon", 0}}, "field 'horizon' = 0 is out of range [1, 10000]"},
      {"pretrain",
       {{"validationFraction", 1}},
       "field 'validationFraction' = 1 is out of range [0, 0.9]"},
      {"pretrain",
       {{"target", "byol"}},
       "field 'target' = \"byol\" is not allowed (one of: stop_gradient, ema, full_gradient)"},
      {"perceive", {{"head", {64, 0}}}, "field 'head[1]' = 0 is out of range [1, 4096]"},
      {"perceive", {{"labelLag", -1}}, "field 'labelLag' = -1 is out of range [0, 100000]"},
      {"perceive", {{"learningRate", 0}}, "field 'learningRate' = 0 is out of range (0, 1]"},
      {"perceive", {{"trainEncoder", "yes"}}, "field 'trainEncoder' must be true or false"},
      {"perceive",
       {{"target", "agent_y"}},
       "field 'target' = \"agent_y\" is not allowed (one of: obstacle_y, obstacle_velocity, "
       "obstacle_cl, agent_cd_forecast)"},
  };
  int survived = 0, lost = 0;
  for (size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    SCOPED_TRACE(c.stage + " " + c.config.dump());
    const std::string path = dir.file("hand-" + std::to_string(i) + ".json");
    writeJson(path, c.config);
    const std::string written = readText(path);
    const std::string error = errorOf([&] {
      if (c.stage == "rl") rlConfigSchema().load(path, rlPreset("reduced"));
      if (c.stage == "pretrain") loadPretrainConfig(path);
      if (c.stage == "perceive") loadPerceiveConfig(path);
    });
    EXPECT_EQ(error, path + ": " + c.message);
    const bool kept = readText(path) == written;
    EXPECT_TRUE(kept);
    survived += error == path + ": " + c.message && kept;
    lost += !kept;
  }
  recordFault("config value outside its range (17 hand-written cases)", int(cases.size()), survived,
              lost);
}

// Through the driver: exit code 1, the message on stderr, and the output folder (with an earlier
// file in it) left as it was.
TEST(ConfigFaults, TheDriverRefusesABadConfigAndTouchesNothing) {
  TempFolder dir;
  struct Case {
    std::string command;
    json config;
    std::string message;
    std::vector<std::string> args;
  };
  const std::vector<Case> cases = {
      {"rl",
       {{"gamma", 1.5}},
       "field 'gamma' = 1.5 is out of range [0, 1]",
       {"--environment", "synthetic", "--encoder", "baseline"}},
      {"pretrain",
       {{"window", 0}},
       "field 'window' = 0 is out of range [1, 100000]",
       {"--data", dir.file("missing.h5")}},
      {"perceive",
       {{"seeds", 0}},
       "field 'seeds' = 0 is out of range [1, 1000]",
       {"--train", dir.file("missing.h5"), "--test", dir.file("missing.h5")}},
  };
  int runs = 0, survived = 0, lost = 0;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.command);
    const std::string out = dir.file(c.command + "-out");
    writeText(out + "/earlier-result.json", "{\"keep\": true}");
    const auto before = snapshotFiles(out);
    const std::string config = writeJson(dir.file(c.command + ".json"), c.config);
    std::vector<std::string> args = {c.command, "--config", config, "--out", out, "--no-plot"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const DriverResult r = runDriver(args, dir.file(c.command + ".log"));
    ++runs;
    const bool refused = r.exitCode == 1 && contains(r.output, config + ": " + c.message);
    const bool untouched = snapshotFiles(out) == before;
    EXPECT_TRUE(refused) << r.exitCode << ": " << r.output;
    EXPECT_TRUE(untouched);
    survived += refused && untouched;
    lost += !untouched;
  }
  recordFault("bad config given to the driver (rl, pretrain, perceive)", runs, survived, lost);
}

}  // namespace
}  // namespace perceptfoam
