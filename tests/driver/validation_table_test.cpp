// The validation suite's table writer, case list, and the in-line oscillation of the case writer
// (no solver run: see tests/solver/validation_solver_test.cpp for that).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "driver/core/command_file.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/numbers.hpp"
#include "driver/fluid/case_writer.hpp"
#include "driver/fluid/trajectory.hpp"
#include "driver/stages/validation.hpp"
#include "test_util.hpp"

namespace perceptfoam {
namespace {

WakeStatistics stats(double cd, double cl, double st) {
  WakeStatistics s;
  s.transient = 75;
  s.windowStart = 76.2;
  s.windowEnd = 148.1;
  s.periods = 12;
  s.cdMean = cd;
  s.clAmplitude = cl;
  s.clMax = cl;
  s.strouhal = s.frequencyFft = st;
  s.strouhalCrossings = s.frequencyCrossings = st;
  return s;
}

ValidationCaseResult result(const std::string& name, const std::string& kind, double cd, double cl,
                            double st) {
  ValidationCaseResult r;
  r.name = name;
  r.description = "test case";
  r.preset = "small";
  r.cells = 8256;
  r.deltaT = 0.02;
  r.duration = 150;
  r.wallSeconds = 900;
  r.stats = stats(cd, cl, st);
  r.quantities = referenceQuantities(kind, r.stats);
  return r;
}

TEST(ValidationTable, ComparesWithThePaperAndTheTargets) {
  ValidationReport report;
  // Re 100: Cd 1% high (meets 3%), Cl amplitude 20% low (misses 10%), St exactly the paper's.
  report.cases.push_back(result("cylinder100", "cylinder100", 1.342 * 1.01, 0.344 * 0.8, 0.167));
  report.cases.push_back(result("oscillating", "oscillating", 1.71 * 1.06, 0.91, 0.16));
  const std::string md = validationTableMarkdown(report);
  EXPECT_NE(md.find("| cylinder100 | small | 8256 | 0.02 | 150.0 (75.0) | 12 | 900 (6.0) | "
                    "mean Cd | 1.3554 | 1.342 | 1.383, 1.350, 1.400, 1.420 | +1.0% | ±3% | yes |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| Cl amplitude | 0.2752 | 0.344 | 0.350, 0.339, 0.340, 0.290 | -20.0% | "
                    "±10% | no |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| St | 0.1670 | 0.167 | Williamson 0.166 | +0.0% | ±3% | yes |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| mean Cd | 1.8126 | 1.710 | 1.70 (Su), 1.68 (Hurlbut) | +6.0% | ±5% | no |"),
            std::string::npos)
      << md;

  // the medium preset's dt 1/90 prints with 6 significant digits, not 17
  ValidationReport medium;
  medium.cases.push_back(result("cylinder100", "cylinder100", 1.34, 0.33, 0.162));
  medium.cases[0].deltaT = 1.0 / 90;
  EXPECT_NE(validationTableMarkdown(medium).find("| 8256 | 0.0111111 | 150.0 (75.0) |"),
            std::string::npos)
      << validationTableMarkdown(medium);

  const nlohmann::json j = validationTableJson(report);
  EXPECT_EQ(j.at("format"), "perceptfoam validation v1");
  ASSERT_EQ(j.at("cases").size(), 2u);
  const nlohmann::json& q = j.at("cases")[0].at("quantities");
  EXPECT_EQ(q[0].at("name"), "mean Cd");
  EXPECT_NEAR(q[0].at("relativeError").get<double>(), 0.01, 1e-12);
  EXPECT_EQ(q[0].at("meetsTarget"), true);
  EXPECT_EQ(q[1].at("meetsTarget"), false);
  EXPECT_DOUBLE_EQ(j.at("cases")[0].at("wallSecondsPerUnit").get<double>(), 6.0);
  EXPECT_EQ(j.at("cases")[0].at("statistics").at("periods"), 12);
  EXPECT_FALSE(j.contains("convergence"));
}

TEST(ValidationTable, MissingEstimatesAndConvergenceSummary) {
  ValidationReport report;
  ValidationCaseResult shortRun = result("cylinder80", "cylinder80", 1.4, NAN, NAN);
  shortRun.stats.periods = 0;
  report.cases.push_back(shortRun);
  report.cases.push_back(result("convergence-small", "convergence", 0.50, 0.80, 0.15));
  report.cases.push_back(result("convergence-medium", "convergence", 0.55, 1.00, 0.16));
  report.convergence = ConvergenceSummary{"small", "medium", 0.50, 0.55, 0.80, 1.00};
  const std::string md = validationTableMarkdown(report);
  // no estimate: "-" for the value, the comparison and the verdict; no paper value at Re 80 Cd
  EXPECT_NE(md.find("| St | - | 0.153 | Williamson 0.15 | - | ±3% | - |"), std::string::npos) << md;
  EXPECT_NE(md.find("| mean Cd | 1.4000 | - | - | - | - | - |"), std::string::npos) << md;
  EXPECT_NE(md.find("mean Cd 0.5000 (small) vs 0.5500 (medium), -9.1%; Cl amplitude 0.8000 vs "
                    "1.0000, -20.0%"),
            std::string::npos)
      << md;
  const nlohmann::json j = validationTableJson(report);
  EXPECT_TRUE(j.at("cases")[0].at("quantities")[2].at("measured").is_null());
  EXPECT_NEAR(j.at("convergence").at("relativeDifferenceCl").get<double>(), -0.2, 1e-12);
}

TEST(ValidationCases, NamesAreCheckedAndOrdered) {
  EXPECT_EQ(validationCaseNames({"convergence", "cylinder100"}),
            (std::vector<std::string>{"cylinder100", "convergence"}));
  EXPECT_EQ(validationCaseNames({"all"}).size(), 5u);
  try {
    validationCaseNames({"cylinder90"});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown case 'cylinder90' (allowed: cylinder80"),
              std::string::npos);
  }
  ValidationOptions options;
  options.outDir = "unused";
  options.duration = 10;
  options.transient = 10;
  try {
    runValidation(options);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("--transient = 10 must be in [0, duration = 10)"),
              std::string::npos)
        << e.what();
  }
}

TEST(ValidationCases, MaxCourantReachesEveryCaseConfigOnlyWhenSet) {
  ValidationOptions options;
  options.duration = 80;
  const nlohmann::json plain = validationCaseConfig(options, "medium", "singleCylinder", 100);
  EXPECT_FALSE(plain.contains("maxCourant"));  // earlier suites' folders stay resumable
  EXPECT_DOUBLE_EQ(plain.at("endTime").get<double>(), 80);
  options.maxCourant = 0.25;
  const CaseConfig halved =
      parseCaseConfig(validationCaseConfig(options, "medium", "twoCylinder", 100), "test");
  EXPECT_DOUBLE_EQ(halved.maxCourant, 0.25);
  EXPECT_DOUBLE_EQ(parseCaseConfig(plain, "test").maxCourant, 0.5);

  options.outDir = "unused";
  options.maxCourant = 1.5;
  try {
    runValidation(options);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("--max-courant = 1.5 must be in (0, 1]"),
              std::string::npos)
        << e.what();
  }
}

// --ddt-scheme reaches every case's config (only when given), the written case's caseParameters
// and fvSchemes; folders written before the field existed stay resumable, and a folder of the
// other scheme is refused rather than run on.
TEST(ValidationCases, DdtSchemeReachesTheCaseAndOlderFoldersStayResumable) {
  ValidationOptions options;
  options.duration = 20;
  const nlohmann::json plain = validationCaseConfig(options, "small", "singleCylinder", 100);
  EXPECT_FALSE(plain.contains("solver"));
  options.ddtScheme = "backward";
  const CaseConfig backward =
      parseCaseConfig(validationCaseConfig(options, "small", "singleCylinder", 100), "test");
  EXPECT_EQ(backward.solver.ddtScheme, "backward");
  EXPECT_EQ(parseCaseConfig(plain, "test").solver.ddtScheme, "Euler");

  options.outDir = "unused";
  options.ddtScheme = "CrankNicolson";
  try {
    runValidation(options);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("validate --ddt-scheme: field 'solver.ddtScheme' = "
                                         "\"CrankNicolson\" is not allowed (one of: Euler, "
                                         "backward)"),
              std::string::npos)
        << e.what();
  }

  TempFolder folder;
  const std::filesystem::path root = folder.path();
  CaseWriterOptions writer = defaultCaseWriterOptions();
  writer.pluginDir = root / "lib";  // writeCase only checks that the plugin exists
  std::filesystem::create_directories(writer.pluginDir);
  std::ofstream(writer.pluginDir / "libperceptFoam.so") << "";
  const std::filesystem::path backwardDir = root / "backward";
  prepareValidationCase(backwardDir, backward, writer);
  EXPECT_NE(readText((backwardDir / "system" / "caseParameters").string())
                .find("\nddtScheme        backward;"),
            std::string::npos);
  EXPECT_NE(readText((backwardDir / "system" / "fvSchemes").string())
                .find("ddtSchemes      { default $ddtScheme; }"),
            std::string::npos);

  // An Euler folder as an earlier version wrote it: no solver.ddtScheme in its perceptfoam.json.
  const std::filesystem::path eulerDir = root / "euler";
  const CaseConfig euler = parseCaseConfig(plain, "test");
  prepareValidationCase(eulerDir, euler, writer);
  const std::string descriptionFile = (eulerDir / "perceptfoam.json").string();
  nlohmann::json description = readJsonFile(descriptionFile);
  ASSERT_EQ(description["config"]["solver"].erase("ddtScheme"), 1u);
  writeJsonAtomically(descriptionFile, description);
  prepareValidationCase(eulerDir, euler, writer);  // resumable: the same case
  try {
    prepareValidationCase(eulerDir, backward, writer);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("holds a case with another config"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("--ddt-scheme"), std::string::npos) << e.what();
  }
  options.ddtScheme.reset();
  options.duration = 40;  // the same case, run on
  prepareValidationCase(
      eulerDir, parseCaseConfig(validationCaseConfig(options, "small", "singleCylinder", 100), "t"),
      writer);
  EXPECT_DOUBLE_EQ(readJsonFile(descriptionFile).at("config").at("endTime").get<double>(), 40);
}

TEST(ValidationCases, RestartIntervalSetsNewCaseWriteIntervalAndMustDivideTheDuration) {
  ValidationOptions options;
  options.duration = 100;
  EXPECT_DOUBLE_EQ(validationCaseConfig(options, "small", "singleCylinder", 100)
                       .at("writeInterval")
                       .get<double>(),
                   10);  // the default, min(10, duration)
  options.restartInterval = 5;
  const CaseConfig every5 =
      parseCaseConfig(validationCaseConfig(options, "small", "singleCylinder", 100), "test");
  EXPECT_DOUBLE_EQ(every5.writeInterval, 5);
  EXPECT_DOUBLE_EQ(every5.endTime, 100);

  // Restarts must fall on sample times: the case config's own check names the field.
  options.restartInterval = 0.25;
  try {
    parseCaseConfig(validationCaseConfig(options, "small", "singleCylinder", 100), "test");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("field 'writeInterval' = 0.25 is not a multiple of "
                                         "sampleInterval = 0.1"),
              std::string::npos)
        << e.what();
  }
  options.outDir = "unused";
  for (const double bad : {30.0, 150.0}) {
    options.restartInterval = bad;
    try {
      runValidation(options);
      FAIL() << bad;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("--restart-interval = " + formatNumber(bad) +
                                           " must be in (0, duration = 100] and divide the "
                                           "duration"),
                std::string::npos)
          << e.what();
    }
  }
}

// A single-cylinder run's sample files as the plugin writes them, restarted at t = 30: lift
// 0.3 sin(2 pi 0.2 t + 0.5) (up-crossings at 5 k - 0.40, between samples), drag 1.3 + 0.05 sin(2 pi
// 0.4 t) (the drag oscillates at twice the lift's frequency, as behind a cylinder).
void writeSyntheticSamples(const std::filesystem::path& caseDir, double end) {
  const double pi = std::acos(-1.0);
  for (const int start : {0, 30}) {
    const auto dir = caseDir / "postProcessing" / "agentTaps" / std::to_string(start);
    std::filesystem::create_directories(dir);
    std::ofstream out(dir / "samples.dat");
    out << "# perceptfoam pressure samples v1\n"
        << "# agentPatch obstacle obstaclePatch none nTaps 2 interval 0.1\n";
    // The first run went on to t = 33 before it was killed; the restart at 30 replaces 30-33.
    const double last = start == 0 ? 33 : end;
    for (int i = start * 10 + 1; i <= int(std::lround(last * 10)); ++i) {
      const double t = 0.1 * i;
      const double cd = 1.3 + 0.05 * std::sin(2 * pi * 0.4 * t) + (start == 0 && t > 30 ? 5 : 0);
      out << formatNumber(t) << " 0 nan " << formatNumber(cd) << " "
          << formatNumber(0.3 * std::sin(2 * pi * 0.2 * t + 0.5)) << " nan nan 0 0\n";
    }
  }
}

TEST(WakeStats, WindowOfACaseFolderUsesTheMergedSampleFiles) {
  TempFolder folder;
  const std::filesystem::path caseDir = folder.path();
  writeSyntheticSamples(caseDir, 60);
  const WakeStatistics s = caseWakeStatistics(caseDir, 10, 50);
  EXPECT_GE(s.windowStart, 10);
  EXPECT_LE(s.windowEnd, 50 + 1e-9);
  EXPECT_EQ(s.periods, 7);           // up-crossings 14.6, 19.6, ..., 49.6
  EXPECT_NEAR(s.cdMean, 1.3, 1e-4);  // the abandoned run's +5 after t = 30 must not leak in
  EXPECT_NEAR(s.clAmplitude, 0.3, 0.3 * 1e-3);
  EXPECT_NEAR(s.frequencyFft, 0.2, 0.2 * 1e-3);
  EXPECT_NEAR(caseWakeStatistics(caseDir, 10, 0).windowEnd, 59.6, 0.01);  // to 0: the last sample

  try {
    caseWakeStatistics(caseDir, 50, 40);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--from 50 is not before the last sample used, t = 40"),
              std::string::npos)
        << e.what();
  }
  try {
    caseWakeStatistics(caseDir / "missing", 10, 0);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing"), std::string::npos) << e.what();
  }
}

TEST(InlineOscillation, ConfigRangesAreChecked) {
  auto parse = [](const std::string& text) {
    return parseCaseConfig(nlohmann::json::parse(text), "osc.json");
  };
  EXPECT_EQ(parse(R"({"obstacle": {"inlineAmplitude": 0.14, "inlineFrequency": 0.33}})")
                .obstacle.inlineAmplitude,
            0.14);
  try {
    parse(R"({"obstacle": {"inlineAmplitude": 0.6}})");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("osc.json: field 'obstacle.inlineAmplitude' = 0.6 is out "
                                         "of range [0, 0.5]"),
              std::string::npos)
        << e.what();
  }
  try {
    parse(R"({"obstacle": {"inlineAmplitude": 0.4, "inlineFrequency": 1}})");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("peak in-line speed 2 pi A f"), std::string::npos)
        << e.what();
  }
}

TEST(InlineOscillation, CommandsAreASineAfterTheFirstQuarterPeriod) {
  CaseConfig config = parseCaseConfig(nlohmann::json::parse(
                                          R"({"geometry": "singleCylinder", "endTime": 40,
              "obstacle": {"inlineAmplitude": 0.14, "inlineFrequency": 0.334}})"),
                                      "osc.json");
  const std::vector<MoveCommand> commands = inlineOscillationCommands(config);
  ASSERT_FALSE(commands.empty());
  EXPECT_GE(commands.back().tEnd, 40);
  const double T = 1 / 0.334;
  for (double t = T / 4; t < 40; t += 0.037) {
    EXPECT_NEAR(halfCosinePosition(commands, 0, t), 0.14 * std::sin(2 * M_PI * 0.334 * t), 1e-12)
        << t;
  }
  config.obstacle.inlineAmplitude = 0;
  EXPECT_TRUE(inlineOscillationCommands(config).empty());
}

TEST(InlineOscillation, CaseCombinesBothMotionsWithMultiMotion) {
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / "perceptfoam-inline-case";
  std::filesystem::remove_all(dir);
  CaseWriterOptions options = defaultCaseWriterOptions();
  options.pluginDir = dir.string() + "-lib";  // writeCase only checks that the plugin exists
  std::filesystem::create_directories(options.pluginDir);
  std::ofstream(options.pluginDir / "libperceptFoam.so") << "";
  const CaseConfig config = parseCaseConfig(nlohmann::json::parse(
                                                R"({"geometry": "singleCylinder", "endTime": 10,
              "obstacle": {"inlineAmplitude": 0.14, "inlineFrequency": 0.334}})"),
                                            "osc.json");
  writeCase(config, dir, options);
  std::ifstream in(dir / "constant" / "dynamicMeshDict");
  std::stringstream dict;
  dict << in.rdbuf();
  const std::string text = dict.str();
  EXPECT_NE(text.find("solidBodyMotionFunction multiMotion;"), std::string::npos) << text;
  EXPECT_NE(text.find("\"<case>/commands/obstacleInline.txt\""), std::string::npos);
  EXPECT_NE(text.find("axis            (1 0 0);"), std::string::npos);
  EXPECT_EQ(text.find("agentZone"), std::string::npos);  // single cylinder
  EXPECT_TRUE(std::filesystem::exists(dir / "commands" / "obstacleInline.txt"));
  std::filesystem::remove_all(dir);
  std::filesystem::remove_all(options.pluginDir);
}

// A written in-line oscillating case, run on from t = 20 to 40: the motion up to 20 is kept, the
// sine goes on, and caseParameters and perceptfoam.json carry the new end.
TEST(CaseExtension, LongerRunKeepsTheMotionAndRecordsTheChange) {
  TempFolder folder;
  const std::filesystem::path root = folder.path();
  const std::filesystem::path dir = root / "case";
  CaseWriterOptions options = defaultCaseWriterOptions();
  options.pluginDir = root / "lib";  // writeCase only checks that the plugin exists
  std::filesystem::create_directories(options.pluginDir);
  std::ofstream(options.pluginDir / "libperceptFoam.so") << "";
  const CaseConfig config =
      parseCaseConfig(nlohmann::json::parse(
                          R"({"geometry": "singleCylinder", "endTime": 20, "writeInterval": 10,
              "obstacle": {"inlineAmplitude": 0.14, "inlineFrequency": 0.33}})"),
                      "osc.json");
  writeCase(config, dir, options);
  const std::string inlineFile = (dir / "commands" / "obstacleInline.txt").string();
  const std::string kickFile = (dir / "commands" / "obstacle.txt").string();
  const std::vector<MoveCommand> before = parseCommandFile(inlineFile);
  const std::vector<MoveCommand> kickBefore = parseCommandFile(kickFile);

  extendCase(dir, 40);
  const std::vector<MoveCommand> after = parseCommandFile(inlineFile);
  ASSERT_GT(after.size(), before.size());
  EXPECT_GE(after.back().tEnd, 40);
  for (double t = 0; t <= 20; t += 0.013) {
    EXPECT_EQ(halfCosinePosition(after, 0, t), halfCosinePosition(before, 0, t)) << t;
  }
  for (double t = 20; t < 40; t += 0.037) {
    EXPECT_NEAR(halfCosinePosition(after, 0, t), 0.14 * std::sin(2 * M_PI * 0.33 * t), 1e-12) << t;
  }
  const std::vector<MoveCommand> kickAfter = parseCommandFile(kickFile);
  for (double t = 0; t <= 40; t += 0.05) {
    EXPECT_NEAR(halfCosinePosition(kickAfter, 0, t), halfCosinePosition(kickBefore, 0, t), 1e-12)
        << t;
  }
  EXPECT_NE(readText((dir / "system" / "caseParameters").string()).find("\nendTime         40;"),
            std::string::npos);
  const nlohmann::json description = readJsonFile((dir / "perceptfoam.json").string());
  EXPECT_DOUBLE_EQ(description.at("config").at("endTime").get<double>(), 40);
  ASSERT_EQ(description.at("extensions").size(), 1u);
  EXPECT_DOUBLE_EQ(description.at("extensions")[0].at("fromEndTime").get<double>(), 20);
  EXPECT_TRUE(description.at("extensions")[0].at("manifest").contains("git"));

  auto expectRefused = [&](double endTime, const std::string& message) {
    const std::string filesBefore =
        readText(inlineFile) + readText(kickFile) + readText((dir / "perceptfoam.json").string());
    try {
      extendCase(dir, endTime);
      FAIL() << endTime;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
    EXPECT_EQ(
        readText(inlineFile) + readText(kickFile) + readText((dir / "perceptfoam.json").string()),
        filesBefore)
        << "a refused extension must leave the case as it was";
  };
  expectRefused(30, "perceptfoam.json: new endTime 30 must be after the case's endTime 40");
  expectRefused(45,
                "new endTime 45 is not a multiple of the case's writeInterval 10 (the run must "
                "end on a restart time); nearest: 50");
  // The longer config is checked by the config's own field table, naming the file and range.
  expectRefused(2e6, "perceptfoam.json: field 'endTime' = 2000000 is out of range (0, 1000000]");
  // A case whose obstacle moved otherwise than its config says cannot be run on from its state.
  std::filesystem::remove(kickFile);
  CommandFileWriter(kickFile).append(MoveCommand{0, 5, 0.2});
  expectRefused(50,
                "obstacle.txt: the commands of endTime 50 move the obstacle differently before "
                "t = 40");
}

}  // namespace
}  // namespace perceptfoam
