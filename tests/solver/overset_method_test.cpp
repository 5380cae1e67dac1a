// The two overset donor searches (solver.oversetMethod) on the real solver: the default
// trackingInverseDistance must give the samples of OpenFOAM's classic inverseDistance, to the last
// printed digit, on every kind of case the project runs. Each test runs the same config twice,
// once per method, and compares every sample (time, positions, forces, all taps) exactly: a donor
// lost by the voxel walk or a hole cut differently changes the taps at the first sample after it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <regex>

#include "driver/fluid/case_writer.hpp"
#include "driver/fluid/openfoam_environment.hpp"
#include "driver/fluid/simulate.hpp"
#include "solver_test_support.hpp"

namespace perceptfoam {
namespace {
namespace fs = std::filesystem;
using testing::configFrom;

std::string readAll(const fs::path& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// The config with solver.oversetMethod set (the rest of `configText` unchanged).
CaseConfig withMethod(const std::string& configText, const std::string& method) {
  nlohmann::json config = nlohmann::json::parse(configText);
  config["solver"]["oversetMethod"] = method;
  return parseCaseConfig(config, "<test config, " + method + ">");
}

// This test's folder for one method's case.
fs::path caseFolder(const std::string& method) {
  const fs::path dir = testing::testCaseDir().string() + "." + method;
  fs::remove_all(dir);
  return dir;
}

MergedSamples samplesOf(const fs::path& caseDir) {
  return readMergedSamples((caseDir / "postProcessing" / "agentTaps").string());
}

// Equal to the last printed digit; NaN (a single cylinder's absent second body) equals NaN.
bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

// The scalar columns of a sample, named for messages.
const std::pair<const char*, double Sample::*> kScalarFields[] = {
    {"agentY", &Sample::agentY},         {"obstacleY", &Sample::obstacleY},
    {"agentCd", &Sample::agentCd},       {"agentCl", &Sample::agentCl},
    {"obstacleCd", &Sample::obstacleCd}, {"obstacleCl", &Sample::obstacleCl}};

// Every sample equal, field by field (doubles as printed by the function object).
void expectIdenticalSamples(const MergedSamples& tracking, const MergedSamples& classic,
                            std::size_t expectedCount) {
  ASSERT_EQ(tracking.samples.size(), expectedCount);
  ASSERT_EQ(classic.samples.size(), expectedCount);
  for (std::size_t i = 0; i < expectedCount; ++i) {
    const Sample& a = tracking.samples[i];
    const Sample& b = classic.samples[i];
    ASSERT_EQ(a.time, b.time);
    for (const auto& [name, field] : kScalarFields)
      EXPECT_TRUE(same(a.*field, b.*field))
          << name << " at t = " << a.time << ": " << a.*field << " vs " << b.*field;
    ASSERT_EQ(a.p.size(), b.p.size());
    std::size_t differingTaps = 0;
    for (std::size_t k = 0; k < a.p.size(); ++k) differingTaps += a.p[k] != b.p[k];
    EXPECT_EQ(differingTaps, 0u) << "t = " << a.time;
  }
}

// Writes the case for each method, runs both with the driver's simulate, compares the samples.
void expectSameSamplesFromBothMethods(const std::string& configText, std::size_t samples) {
  const fs::path tracking = caseFolder("tracking"), classic = caseFolder("classic");
  writeCase(withMethod(configText, "trackingInverseDistance"), tracking,
            defaultCaseWriterOptions());
  writeCase(withMethod(configText, "inverseDistance"), classic, defaultCaseWriterOptions());
  simulateCase(tracking, {});
  simulateCase(classic, {});
  expectIdenticalSamples(samplesOf(tracking), samplesOf(classic), samples);
}

TEST(OversetMethod, CaseFilesNameTheMethodAndTheVoxelGridOfTheRule) {
  const fs::path tracking = caseFolder("tracking"), classic = caseFolder("classic");
  writeCase(withMethod("{}", "trackingInverseDistance"), tracking, defaultCaseWriterOptions());
  writeCase(withMethod(R"({"geometry": "singleCylinder"})", "inverseDistance"), classic,
            defaultCaseWriterOptions());
  // small two-cylinder: 9,792 cells, floor(sqrt(9792)) = 98, three zones.
  EXPECT_NE(readAll(tracking / "system" / "caseParameters")
                .find("oversetSearch   { method trackingInverseDistance; searchBoxDivisions ((98 "
                      "98 1) (98 98 1) (98 98 1)); }"),
            std::string::npos);
  // inverseDistance reads searchBoxDivisions as one vector: none is written for it.
  EXPECT_NE(readAll(classic / "system" / "caseParameters")
                .find("oversetSearch   { method inverseDistance; }"),
            std::string::npos);
  EXPECT_EQ(searchBoxDivisions(8256, 2), "((90 90 1) (90 90 1))");  // small single cylinder
  EXPECT_EQ(searchBoxDivisions(9792 / 2, 3), "((69 69 1) (69 69 1) (69 69 1))");  // -np 2
}

// (a) A data-set case: the obstacle on a random chain of moves, the agent on scripted moves.
TEST(OversetMethod, DataSetCaseWithBothCylindersMovingGivesIdenticalSamples) {
  expectSameSamplesFromBothMethods(R"({ "endTime": 3, "writeInterval": 3,
      "obstacle": { "mode": "random", "seed": 1, "speedRange": [0.3, 0.6] },
      "agent": { "commands": [[0.3, 1.5, 0.9], [1.6, 2.8, -0.9]] } })",
                                   30);
}

// (c) The single cylinder of the validation suite, oscillating in line (its moving case).
TEST(OversetMethod, SingleOscillatingCylinderGivesIdenticalSamples) {
  expectSameSamplesFromBothMethods(R"({ "geometry": "singleCylinder", "endTime": 3,
      "writeInterval": 3, "obstacle": { "inlineAmplitude": 0.14, "inlineFrequency": 0.3 } })",
                                   30);
}

// Fast moves: at dt 0.05 the agent crosses 1.6 D in 0.5 units three times, up to 0.25 D (three
// quarters of a box cell, 7 disc wall cells) per step and a box cell in under two steps, so each
// step's donors lie cells away from the last step's: a walk that started from stale donors and
// stopped early would show here. (Faster moves trip the driver's |Cl| > 100 divergence check on
// the added-mass force alone.)
TEST(OversetMethod, DiscMovingSeveralCellsPerStepGivesIdenticalSamples) {
  expectSameSamplesFromBothMethods(R"({ "endTime": 2, "writeInterval": 2, "deltaT": 0.05,
      "agent": { "commands": [[0.4, 0.9, 0.8], [0.9, 1.4, -0.8], [1.4, 1.9, 0.8]] } })",
                                   20);
}

// (b) The coupled RL case: the solver waits for each move the driver sends.
TEST(OversetMethod, CoupledCaseWithLiveMovesGivesIdenticalSamples) {
  const std::string configText = R"({ "endTime": 100, "writeInterval": 100,
      "agent": { "waitForCommands": true, "commandTimeout": 300 } })";
  std::vector<std::vector<Sample>> runs;
  for (const std::string method : {"trackingInverseDistance", "inverseDistance"}) {
    const fs::path caseDir = caseFolder(method);
    writeCase(withMethod(configText, method), caseDir, defaultCaseWriterOptions());
    SolverRunOptions options;
    options.stallTimeout = 300;
    OpenFoamEnvironment environment(caseDir, options);
    environment.reset();
    std::vector<Sample> samples;
    for (const AgentMove& move : {AgentMove{0.8, 1.0}, AgentMove{-0.6, 1.0}, AgentMove{0.0, 1.0}})
      for (const Sample& s : environment.step(move)) samples.push_back(s);
    environment.close();
    runs.push_back(samples);
  }
  MergedSamples tracking, classic;
  tracking.samples = runs[0];
  classic.samples = runs[1];
  expectIdenticalSamples(tracking, classic, 30);
}

// (d) mpirun -np 2 (hierarchical 2 x 1): each processor voxelises its own part, so the tracking
// grid counts one processor's cells, as inverseDistance does. Not identical here: measured over
// these 2 units from the impulsive start, agent Cd differs by <= 6e-4 (0.025%), Cl by <= 3e-3,
// the obstacle's Cd and Cl by <= 2e-3, taps by <= 8e-3 (0.2% of their range), largest at t = 1
// and not growing. The classic method gives the same samples with the grid set to (69 69 1)
// explicitly, so the difference is in the tracking search across the processor boundary (it
// walks from the processor patch to the nearest cell where the octree finds the containing
// one), not in the hole cutting. Bounds: 3x the measured.
TEST(OversetMethod, DecomposedRunOnTwoProcessorsStaysWithinStatedBounds) {
  const std::string configText = R"({ "endTime": 2, "writeInterval": 2,
      "obstacle": { "mode": "random", "seed": 4, "speedRange": [0.3, 0.6] },
      "agent": { "commands": [[0.3, 1.5, -0.8]] } })";
  std::vector<fs::path> cases;
  for (const std::string method : {"trackingInverseDistance", "inverseDistance"}) {
    const fs::path caseDir = caseFolder(method);
    writeCase(withMethod(configText, method), caseDir, defaultCaseWriterOptions());
    const fs::path parameters = caseDir / "system" / "caseParameters";
    std::string text = readAll(parameters);
    text = std::regex_replace(text, std::regex(R"(\(98 98 1\))"), "(69 69 1)");
    std::ofstream(parameters) << text;
    std::ofstream(caseDir / "system" / "decomposeParDict")
        << "FoamFile { version 2.0; format ascii; class dictionary; object decomposeParDict; }\n"
           "numberOfSubdomains 2;\nmethod hierarchical;\ncoeffs { n (2 1 1); }\n";
    const std::string command =
        "cd '" + caseDir.string() +
        "' && ./Allrun mesh > log.mesh 2>&1 && . ./caseEnvironment && decomposePar > "
        "log.decomposePar 2>&1 && mpirun --allow-run-as-root --oversubscribe -np 2 "
        "overPimpleDyMFoam -parallel > log.parallel 2>&1";
    ASSERT_EQ(std::system(command.c_str()), 0) << "see " << caseDir / "log.parallel";
    cases.push_back(caseDir);
  }
  EXPECT_NE(readAll(cases[0] / "log.parallel").find("Time = 2"), std::string::npos);
  const MergedSamples tracking = samplesOf(cases[0]), classic = samplesOf(cases[1]);
  ASSERT_EQ(tracking.samples.size(), 20u);
  ASSERT_EQ(classic.samples.size(), 20u);
  for (std::size_t i = 0; i < 20; ++i) {
    const Sample& a = tracking.samples[i];
    const Sample& b = classic.samples[i];
    ASSERT_EQ(a.time, b.time);
    EXPECT_EQ(a.agentY, b.agentY);
    EXPECT_EQ(a.obstacleY, b.obstacleY);
    EXPECT_NEAR(a.agentCd, b.agentCd, 2e-3) << "t = " << a.time;
    EXPECT_NEAR(a.agentCl, b.agentCl, 1e-2) << "t = " << a.time;
    EXPECT_NEAR(a.obstacleCd, b.obstacleCd, 6e-3) << "t = " << a.time;
    EXPECT_NEAR(a.obstacleCl, b.obstacleCl, 6e-3) << "t = " << a.time;
    for (std::size_t k = 0; k < a.p.size(); ++k)
      ASSERT_NEAR(a.p[k], b.p[k], 2.5e-2) << "tap " << k << " at t = " << a.time;
  }
}

}  // namespace
}  // namespace perceptfoam
