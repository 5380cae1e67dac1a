#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <set>

#include "driver/fluid/case_config.hpp"

namespace perceptfoam {
namespace {

using nlohmann::json;

// The exact message parseCaseConfig throws for `text`, or "" if it accepts it.
std::string errorOf(const std::string& text) {
  try {
    parseCaseConfig(json::parse(text), "cfg.json");
  } catch (const ConfigError& error) {
    return error.what();
  }
  return "";
}

TEST(Config, EmptyObjectGivesAllDefaults) {
  CaseConfig c = parseCaseConfig(json::object(), "cfg.json");
  EXPECT_EQ(c.preset, "small");
  EXPECT_EQ(c.geometry, "twoCylinder");
  EXPECT_EQ(c.Re, 100);
  EXPECT_EQ(c.spacing, 6);
  EXPECT_EQ(c.maxCourant, 0.5);
  EXPECT_FALSE(c.deltaT.has_value());
  EXPECT_EQ(c.sampleInterval, 0.1);
  EXPECT_EQ(c.endTime, 20);
  EXPECT_EQ(c.writeInterval, 5);
  EXPECT_EQ(c.nTaps, 200);
  EXPECT_TRUE(c.startupKick.enabled);
  EXPECT_EQ(c.startupKick.amplitude, 0.3);
  EXPECT_EQ(c.startupKick.duration, 6);
  EXPECT_EQ(c.obstacle.mode, "fixed");
  EXPECT_EQ(c.obstacle.seed, 1u);
  EXPECT_EQ(c.obstacle.speedRange[0], 0.2);
  EXPECT_EQ(c.obstacle.speedRange[1], 0.4);
  EXPECT_EQ(c.obstacle.yRange[0], -1);
  EXPECT_EQ(c.obstacle.pause, 5);
  EXPECT_EQ(c.obstacle.sinusoidPeriod, 20);
  EXPECT_TRUE(c.agent.commands.empty());
  EXPECT_FALSE(c.agent.waitForCommands);
  EXPECT_EQ(c.agent.commandTimeout, 600);
  EXPECT_EQ(c.solver.nCorrectors, 2);
  EXPECT_EQ(c.solver.nOuterCorrectors, 1);
  EXPECT_EQ(c.solver.pTolerance, 1e-6);
  EXPECT_EQ(c.solver.ddtScheme, "Euler");
  EXPECT_EQ(c.solver.oversetMethod, "trackingInverseDistance");
}

TEST(Config, ReadsEveryKindOfField) {
  CaseConfig c = parseCaseConfig(json::parse(R"({
    "preset": "paperFine", "geometry": "twoCylinder", "Re": 150, "deltaT": 0.025, "nTaps": 64,
    "startupKick": {"enabled": false, "amplitude": 0.5},
    "obstacle": {"mode": "intermittent", "seed": 18446744073709551615, "speedRange": [0.3, 0.3],
                 "yRange": [-0.5, 0.75], "pause": 2.5},
    "agent": {"y0": -0.25, "commands": [[0, 5, 0.5], [5, 10, -0.5], [12, 13, 0]],
              "waitForCommands": true, "commandTimeout": 30},
    "solver": {"nCorrectors": 3, "pTolerance": 1e-8, "ddtScheme": "backward"}})"),
                                 "cfg.json");
  EXPECT_EQ(c.preset, "paperFine");
  EXPECT_EQ(c.Re, 150);
  EXPECT_EQ(*c.deltaT, 0.025);
  EXPECT_EQ(c.nTaps, 64);
  EXPECT_FALSE(c.startupKick.enabled);
  EXPECT_EQ(c.startupKick.amplitude, 0.5);
  EXPECT_EQ(c.obstacle.mode, "intermittent");
  EXPECT_EQ(c.obstacle.seed, 18446744073709551615ull);
  EXPECT_EQ(c.obstacle.yRange[1], 0.75);
  EXPECT_EQ(c.obstacle.pause, 2.5);
  ASSERT_EQ(c.agent.commands.size(), 3u);
  EXPECT_EQ(c.agent.commands[2], (MoveCommand{12, 13, 0}));
  EXPECT_TRUE(c.agent.waitForCommands);
  EXPECT_EQ(c.solver.nCorrectors, 3);
  EXPECT_EQ(c.solver.nOuterCorrectors, 1);
  EXPECT_EQ(c.solver.ddtScheme, "backward");
}

TEST(Config, ToJsonRoundTripsAndIsComplete) {
  CaseConfig c = parseCaseConfig(
      json::parse(R"({"Re": 120, "deltaT": 0.02, "agent": {"commands": [[1, 2, 0.5]]}})"), "a");
  json resolved = toJson(c);
  EXPECT_EQ(toJson(parseCaseConfig(resolved, "b")), resolved);
  EXPECT_EQ(resolved["deltaT"], 0.02);
  EXPECT_TRUE(toJson(CaseConfig{})["deltaT"].is_null());
  EXPECT_EQ(resolved["agent"]["commands"], json::parse("[[1.0, 2.0, 0.5]]"));
}

TEST(Config, UnknownFieldsAreRejectedWithTheAllowedList) {
  EXPECT_EQ(errorOf(R"({"obstcle": {}})"),
            "cfg.json: unknown field 'obstcle' (allowed: preset, geometry, Re, spacing, "
            "maxCourant, deltaT, sampleInterval, endTime, writeInterval, nTaps, startupKick, "
            "obstacle, agent, solver)");
  EXPECT_EQ(errorOf(R"({"solver": {"nCorrector": 2}})"),
            "cfg.json: unknown field 'solver.nCorrector' (allowed: nCorrectors, "
            "nOuterCorrectors, pTolerance, ddtScheme, oversetMethod)");
}

TEST(Config, WrongTypesAreRejected) {
  EXPECT_EQ(errorOf(R"({"Re": "100"})"), "cfg.json: field 'Re' must be a number");
  EXPECT_EQ(errorOf(R"({"Re": true})"), "cfg.json: field 'Re' must be a number");
  EXPECT_EQ(errorOf(R"({"nTaps": 200.5})"), "cfg.json: field 'nTaps' must be an integer");
  EXPECT_EQ(errorOf(R"({"deltaT": "auto"})"), "cfg.json: field 'deltaT' must be a number or null");
  EXPECT_EQ(errorOf(R"({"obstacle": 3})"), "cfg.json: field 'obstacle' must be an object");
  EXPECT_EQ(errorOf(R"({"startupKick": {"enabled": 1}})"),
            "cfg.json: field 'startupKick.enabled' must be true or false");
  EXPECT_EQ(errorOf(R"({"obstacle": {"seed": 1.5}})"),
            "cfg.json: field 'obstacle.seed' must be an integer");
  EXPECT_EQ(errorOf(R"({"obstacle": {"speedRange": 0.3}})"),
            "cfg.json: field 'obstacle.speedRange' must be an array of two numbers [lo, hi]");
  EXPECT_EQ(errorOf(R"({"agent": {"commands": [[0, 1]]}})"),
            "cfg.json: field 'agent.commands[0]' must be an array of three numbers "
            "[tStart, tEnd, yTarget]");
  EXPECT_EQ(errorOf(R"({"preset": 1})"),
            "cfg.json: field 'preset' must be a string (one of: small, medium, paperCoarse, "
            "paperFine)");
  EXPECT_EQ(errorOf("[1, 2]"), "cfg.json: the configuration must be a JSON object");
}

TEST(Config, OutOfRangeValuesAreRejected) {
  EXPECT_EQ(errorOf(R"({"preset": "huge"})"),
            "cfg.json: field 'preset' = \"huge\" is not allowed (one of: small, medium, "
            "paperCoarse, paperFine)");
  EXPECT_EQ(errorOf(R"({"geometry": "three"})"),
            "cfg.json: field 'geometry' = \"three\" is not allowed (one of: twoCylinder, "
            "singleCylinder)");
  EXPECT_EQ(errorOf(R"({"Re": 5})"), "cfg.json: field 'Re' = 5 is out of range [10, 300]");
  EXPECT_EQ(errorOf(R"({"Re": 300.5})"), "cfg.json: field 'Re' = 300.5 is out of range [10, 300]");
  EXPECT_EQ(errorOf(R"({"spacing": 4.9})"),
            "cfg.json: field 'spacing' = 4.9 is out of range [5, 10]");
  EXPECT_EQ(errorOf(R"({"maxCourant": 0})"),
            "cfg.json: field 'maxCourant' = 0 is out of range (0, 1]");
  EXPECT_EQ(errorOf(R"({"deltaT": -0.01})"),
            "cfg.json: field 'deltaT' = -0.01 is out of range > 0");
  EXPECT_EQ(errorOf(R"({"sampleInterval": 0.001})"),
            "cfg.json: field 'sampleInterval' = 0.001 is out of range [0.01, 10]");
  EXPECT_EQ(errorOf(R"({"endTime": 2e6})"),
            "cfg.json: field 'endTime' = 2000000 is out of range (0, 1000000]");
  EXPECT_EQ(errorOf(R"({"nTaps": 7})"), "cfg.json: field 'nTaps' = 7 is out of range [8, 2000]");
  EXPECT_EQ(errorOf(R"({"startupKick": {"start": -1}})"),
            "cfg.json: field 'startupKick.start' = -1 is out of range >= 0");
  EXPECT_EQ(errorOf(R"({"startupKick": {"amplitude": 1.5}})"),
            "cfg.json: field 'startupKick.amplitude' = 1.5 is out of range [0, 1]");
  EXPECT_EQ(errorOf(R"({"startupKick": {"duration": 0}})"),
            "cfg.json: field 'startupKick.duration' = 0 is out of range (0, 100]");
  EXPECT_EQ(errorOf(R"({"obstacle": {"mode": "wobble"}})"),
            "cfg.json: field 'obstacle.mode' = \"wobble\" is not allowed (one of: fixed, random, "
            "intermittent, sinusoid)");
  EXPECT_EQ(errorOf(R"({"obstacle": {"seed": -3}})"),
            "cfg.json: field 'obstacle.seed' = -3 is out of range (integer >= 0)");
  EXPECT_EQ(errorOf(R"({"obstacle": {"y": 1.01}})"),
            "cfg.json: field 'obstacle.y' = 1.01 is out of range [-1, 1]");
  EXPECT_EQ(errorOf(R"({"obstacle": {"speedRange": [0, 0.4]}})"),
            "cfg.json: field 'obstacle.speedRange[0]' = 0 is out of range (0, 2]");
  EXPECT_EQ(errorOf(R"({"obstacle": {"speedRange": [0.2, 2.5]}})"),
            "cfg.json: field 'obstacle.speedRange[1]' = 2.5 is out of range (0, 2]");
  EXPECT_EQ(errorOf(R"({"obstacle": {"yRange": [-1.5, 1]}})"),
            "cfg.json: field 'obstacle.yRange[0]' = -1.5 is out of range [-1, 1]");
  EXPECT_EQ(errorOf(R"({"obstacle": {"minMoveTime": 0}})"),
            "cfg.json: field 'obstacle.minMoveTime' = 0 is out of range (0, 100]");
  EXPECT_EQ(errorOf(R"({"obstacle": {"pause": 1001}})"),
            "cfg.json: field 'obstacle.pause' = 1001 is out of range [0, 1000]");
  EXPECT_EQ(errorOf(R"({"obstacle": {"sinusoidAmplitude": 0}})"),
            "cfg.json: field 'obstacle.sinusoidAmplitude' = 0 is out of range (0, 1]");
  EXPECT_EQ(errorOf(R"({"obstacle": {"sinusoidPeriod": 0}})"),
            "cfg.json: field 'obstacle.sinusoidPeriod' = 0 is out of range (0, 1000]");
  EXPECT_EQ(errorOf(R"({"agent": {"y0": -2}})"),
            "cfg.json: field 'agent.y0' = -2 is out of range [-1, 1]");
  EXPECT_EQ(errorOf(R"({"agent": {"commandTimeout": 0}})"),
            "cfg.json: field 'agent.commandTimeout' = 0 is out of range (0, 86400]");
  EXPECT_EQ(errorOf(R"({"solver": {"nCorrectors": 0}})"),
            "cfg.json: field 'solver.nCorrectors' = 0 is out of range [1, 10]");
  EXPECT_EQ(errorOf(R"({"solver": {"nOuterCorrectors": 11}})"),
            "cfg.json: field 'solver.nOuterCorrectors' = 11 is out of range [1, 10]");
  EXPECT_EQ(errorOf(R"({"solver": {"pTolerance": 0.1}})"),
            "cfg.json: field 'solver.pTolerance' = 0.1 is out of range (0, 0.01]");
  EXPECT_EQ(errorOf(R"({"solver": {"ddtScheme": "CrankNicolson"}})"),
            "cfg.json: field 'solver.ddtScheme' = \"CrankNicolson\" is not allowed (one of: "
            "Euler, backward)");
  EXPECT_EQ(errorOf(R"({"solver": {"oversetMethod": "cellVolumeWeight"}})"),
            "cfg.json: field 'solver.oversetMethod' = \"cellVolumeWeight\" is not allowed (one "
            "of: trackingInverseDistance, inverseDistance)");
  EXPECT_EQ(parseCaseConfig(json::parse(R"({"solver": {"oversetMethod": "inverseDistance"}})"),
                            "cfg.json")
                .solver.oversetMethod,
            "inverseDistance");
}

TEST(Config, AgentCommandsFollowTheCommandFileRules) {
  EXPECT_EQ(errorOf(R"({"agent": {"commands": [[5, 4, 0.5]]}})"),
            "cfg.json: field 'agent.commands[0]' = [5,4,0.5]: tEnd 4 <= tStart 5 (a move must "
            "take time)");
  EXPECT_EQ(errorOf(R"({"agent": {"commands": [[0, 4, 0.5], [3, 6, 0]]}})"),
            "cfg.json: field 'agent.commands[1]' = [3,6,0]: tStart 3 < tEnd 4 of the previous "
            "command (moves must not overlap)");
  EXPECT_EQ(errorOf(R"({"agent": {"commands": [[0, 4, 1.5]]}})"),
            "cfg.json: field 'agent.commands[0]' = [0,4,1.5]: yTarget 1.5 is outside [-1, 1]");
}

TEST(Config, CrossFieldRules) {
  EXPECT_EQ(errorOf(R"({"deltaT": 0.03})"),
            "cfg.json: field 'deltaT' = 0.03 does not divide sampleInterval = 0.1 (to 1e-9 "
            "relative; samples must fall on time steps); nearest valid values: "
            "0.03333333333333333 (sampleInterval/3), 0.025 (sampleInterval/4)");
  EXPECT_EQ(errorOf(R"({"deltaT": 0.2})"),
            "cfg.json: field 'deltaT' = 0.2 does not divide sampleInterval = 0.1 (to 1e-9 "
            "relative; samples must fall on time steps); nearest valid values: 0.1 "
            "(sampleInterval/1)");
  EXPECT_EQ(errorOf(R"({"deltaT": 0.02})"), "");
  EXPECT_EQ(errorOf(R"({"deltaT": 0.1})"), "");
  EXPECT_EQ(errorOf(R"({"deltaT": 0.0333333333333})"), "");  // 1e-9 relative is enough
  EXPECT_EQ(errorOf(R"({"writeInterval": 5.05})"),
            "cfg.json: field 'writeInterval' = 5.05 is not a multiple of sampleInterval = 0.1 "
            "(restarts must fall on sample times); nearest valid values: 5, 5.1");
  EXPECT_EQ(errorOf(R"({"writeInterval": 0.05})"),
            "cfg.json: field 'writeInterval' = 0.05 is not a multiple of sampleInterval = 0.1 "
            "(restarts must fall on sample times); nearest valid values: 0.1");
  EXPECT_EQ(errorOf(R"({"writeInterval": 0.3})"), "");
  EXPECT_EQ(errorOf(R"({"writeInterval": 50, "endTime": 10})"), "");  // no order required
  EXPECT_EQ(errorOf(R"({"obstacle": {"speedRange": [0.4, 0.2]}})"),
            "cfg.json: field 'obstacle.speedRange' = [0.4, 0.2] must have lo <= hi");
  EXPECT_EQ(errorOf(R"({"obstacle": {"yRange": [0.5, 0.5]}})"),
            "cfg.json: field 'obstacle.yRange' = [0.5, 0.5] must have lo < hi");
  EXPECT_EQ(errorOf(R"({"obstacle": {"sinusoidMean": 0.6}})"),
            "cfg.json: fields 'obstacle.sinusoidMean' = 0.6 and 'obstacle.sinusoidAmplitude' = "
            "0.5 move the obstacle over [0.09999999999999998, 1.1], which leaves [-1, 1] (mean +- "
            "amplitude must stay within [-1, 1])");
  EXPECT_EQ(errorOf(R"({"geometry": "singleCylinder", "obstacle": {"mode": "random"}})"),
            "cfg.json: field 'obstacle.mode' = \"random\" needs geometry \"twoCylinder\" (a "
            "single-cylinder case has no obstacle to move; allowed with singleCylinder: fixed)");
}

TEST(Config, LoadFileNamesTheFileAndAllowsComments) {
  std::string path = ::testing::TempDir() + "/config_test.json";
  {
    std::ofstream out(path);
    out << "{\n  // a comment\n  \"Re\": 50\n}\n";
  }
  EXPECT_EQ(loadCaseConfig(path).Re, 50);
  {
    std::ofstream out(path);
    out << "{\n  \"Re\": 50,\n}\n";
  }
  try {
    loadCaseConfig(path);
    FAIL() << "trailing comma accepted";
  } catch (const ConfigError& error) {
    EXPECT_EQ(std::string(error.what()).rfind(path + ": not valid JSON: ", 0), 0u) << error.what();
    EXPECT_NE(std::string(error.what()).find("line 3"), std::string::npos) << error.what();
  }
  {
    std::ofstream out(path);
    out << R"({"obstacle": {"speedRange": [0, 1]}})";
  }
  try {
    loadCaseConfig(path);
    FAIL();
  } catch (const ConfigError& error) {
    EXPECT_EQ(std::string(error.what()),
              path + ": field 'obstacle.speedRange[0]' = 0 is out of range (0, 2]");
  }
  std::remove(path.c_str());
  EXPECT_THROW(
      {
        try {
          loadCaseConfig(path);
        } catch (const ConfigError& error) {
          EXPECT_EQ(std::string(error.what()), path + ": cannot open the configuration file");
          throw;
        }
      },
      ConfigError);
}

TEST(Config, DocumentationCoversEveryResolvedField) {
  // Every leaf of the resolved JSON has a documentation row and vice versa.
  std::set<std::string> documented;
  for (const ConfigFieldDoc& doc : caseConfigSchema().docs()) {
    EXPECT_FALSE(doc.meaning.empty()) << doc.name;
    EXPECT_FALSE(doc.allowed.empty()) << doc.name;
    if (doc.type != "object") documented.insert(doc.name);
  }
  std::set<std::string> resolved;
  json flat = toJson(CaseConfig{});
  for (auto& [key, value] : flat.items()) {
    if (value.is_object()) {
      for (auto& [inner, unused] : value.items()) resolved.insert(key + "." + inner);
    } else {
      resolved.insert(key);
    }
  }
  EXPECT_EQ(documented, resolved);
  auto docs = caseConfigSchema().docs();
  EXPECT_EQ(docs[2].name, "Re");
  EXPECT_EQ(docs[2].defaultValue, "100.0");
  EXPECT_EQ(docs[2].allowed, "[10, 300]");
  std::string table = caseConfigSchema().markdownTable();
  EXPECT_NE(table.find("| `obstacle.speedRange` | [number, number] | `[0.2,0.4]` | each in (0, 2], "
                       "lo <= hi |"),
            std::string::npos)
      << table;
}

}  // namespace
}  // namespace perceptfoam
