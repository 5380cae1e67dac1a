// Short runs of the real solver (overPimpleDyMFoam) on the small preset: sampling, commanded
// motion, coupling and failure handling of the fluid environment.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <numeric>
#include <sstream>
#include <thread>

#include "driver/core/command_file.hpp"
#include "driver/core/process.hpp"
#include "driver/core/sample_file.hpp"
#include "driver/fluid/openfoam_environment.hpp"
#include "driver/fluid/simulate.hpp"
#include "driver/fluid/trajectory.hpp"
#include "solver_test_support.hpp"
#include "tests/faults/fault_table.hpp"

namespace perceptfoam {
namespace {
namespace fs = std::filesystem;
using testing::configFrom;
using testing::writeTestCase;

MergedSamples samplesOf(const fs::path& caseDir) {
  return readMergedSamples((caseDir / "postProcessing" / "agentTaps").string());
}

std::string readAll(const fs::path& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Adds OpenFOAM's own forceCoeffs function object for a patch to the case's controlDict, as an
// independent check of the force coefficients the pressureTaps function object records.
void addForceCoeffs(const fs::path& caseDir, const std::string& patch, const std::string& cofR) {
  const fs::path controlDict = caseDir / "system" / "controlDict";
  std::string text = readAll(controlDict);
  const std::string entry =
      "functions\n{\n    coeffs_" + patch +
      "\n    {\n        type forceCoeffs; libs (\"libforces.so\"); patches (" + patch +
      "); rho rhoInf; rhoInf 1; magUInf 1; lRef 1; Aref 1; CofR " + cofR +
      "; liftDir (0 1 0); dragDir (1 0 0); pitchAxis (0 0 1);\n"
      "        writeControl timeStep; writeInterval 1;\n    }\n";
  text.replace(text.find("functions\n{\n"), 12, entry);
  std::ofstream(controlDict) << text;
}

// forceCoeffs' coefficient.dat as time -> (Cd, Cl).
std::map<long long, std::pair<double, double>> forceCoeffsAtSamples(const fs::path& caseDir,
                                                                    const std::string& patch) {
  std::ifstream in(caseDir / "postProcessing" / ("coeffs_" + patch) / "0" / "coefficient.dat");
  std::map<long long, std::pair<double, double>> byIndex;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    double t, cd, cs, cl;
    fields >> t >> cd >> cs >> cl;
    const double k = t / 0.1;
    if (std::abs(k - std::round(k)) < 1e-6) byIndex[std::llround(k)] = {cd, cl};
  }
  return byIndex;
}

// The agent following scripted moves (written into its command file by gen-case) while the
// obstacle makes its start-up kick: sample times, tap count, positions against the commanded
// half-cosine trajectories, and the force coefficients against OpenFOAM's forceCoeffs.
TEST(TwoCylinderRun, SamplesEveryTenthAndFollowsCommandedMoves) {
  const CaseConfig config = configFrom(R"({
    "endTime": 3, "writeInterval": 1,
    "agent": { "commands": [[0.5, 1.5, 0.5], [2.0, 2.6, -0.2]] } })");
  const fs::path caseDir = writeTestCase(config);
  addForceCoeffs(caseDir, "agent", "(6 0 0)");
  addForceCoeffs(caseDir, "obstacle", "(0 0 0)");
  const SimulateResult result = simulateCase(caseDir, {});

  const MergedSamples merged = samplesOf(caseDir);
  ASSERT_EQ(merged.samples.size(), 30u);
  EXPECT_EQ(result.samples, 30u);
  EXPECT_TRUE(merged.gaps.empty());
  EXPECT_EQ(merged.header.nTaps, 200);

  const HalfCosineTrajectory agent(config.agent.commands, 0.0);
  const HalfCosineTrajectory obstacle(obstacleCommands(config), 0.0);
  const auto agentForces = forceCoeffsAtSamples(caseDir, "agent");
  const auto obstacleForces = forceCoeffsAtSamples(caseDir, "obstacle");
  for (std::size_t i = 0; i < merged.samples.size(); ++i) {
    const Sample& s = merged.samples[i];
    EXPECT_NEAR(s.time, 0.1 * double(i + 1), 1e-9);
    ASSERT_EQ(s.p.size(), 200u);
    EXPECT_NEAR(s.agentY, agent.position(s.time), 1e-9) << "t = " << s.time;
    EXPECT_NEAR(s.obstacleY, obstacle.position(s.time), 1e-9) << "t = " << s.time;
    const long long k = std::llround(s.time / 0.1);
    ASSERT_TRUE(agentForces.count(k)) << "forceCoeffs has no value at t = " << s.time;
    EXPECT_NEAR(s.agentCd, agentForces.at(k).first, 1e-6 * std::abs(agentForces.at(k).first));
    EXPECT_NEAR(s.agentCl, agentForces.at(k).second, 1e-6);
    EXPECT_NEAR(s.obstacleCd, obstacleForces.at(k).first,
                1e-6 * std::abs(obstacleForces.at(k).first));
    EXPECT_NEAR(s.obstacleCl, obstacleForces.at(k).second, 1e-6);
  }
  // End of each move is the target; the hold between moves keeps y fixed.
  EXPECT_NEAR(merged.samples[14].agentY, 0.5, 1e-9);  // t = 1.5
  for (int i = 14; i <= 19; ++i) EXPECT_NEAR(merged.samples[i].agentY, 0.5, 1e-9);
  EXPECT_NEAR(merged.samples[25].agentY, -0.2, 1e-9);  // t = 2.6
  EXPECT_NEAR(merged.samples[29].agentY, -0.2, 1e-9);  // held to the end
  // Half-cosine: halfway through the first move the agent is halfway, moving fastest.
  EXPECT_NEAR(merged.samples[9].agentY, 0.25, 1e-9);  // t = 1.0

  EXPECT_TRUE(fs::exists(result.dataFile));
  EXPECT_TRUE(fs::exists(result.dataFile.string() + ".manifest.json"));
}

// OpenFOAM's own forces function object for a patch: per time, the total, pressure and viscous
// force (per unit span; the mesh is one cell thick), as (x, y) pairs.
struct PatchForces {
  double total[2], pressure[2], viscous[2];
};
void addForces(const fs::path& caseDir, const std::string& patch, const std::string& cofR) {
  const fs::path controlDict = caseDir / "system" / "controlDict";
  std::string text = readAll(controlDict);
  const std::string entry = "functions\n{\n    forces_" + patch +
                            "\n    {\n        type forces; libs (\"libforces.so\"); patches (" +
                            patch + "); rho rhoInf; rhoInf 1; CofR " + cofR +
                            ";\n        writeControl timeStep; writeInterval 1;\n    }\n";
  text.replace(text.find("functions\n{\n"), 12, entry);
  std::ofstream(controlDict) << text;
}
std::map<long long, PatchForces> forcesAtSamples(const fs::path& caseDir,
                                                 const std::string& patch) {
  std::ifstream in(caseDir / "postProcessing" / ("forces_" + patch) / "0" / "force.dat");
  std::map<long long, PatchForces> byIndex;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    for (char& c : line)
      if (c == '(' || c == ')') c = ' ';
    std::istringstream fields(line);
    double t, z;
    PatchForces f{};
    fields >> t >> f.total[0] >> f.total[1] >> z >> f.pressure[0] >> f.pressure[1] >> z >>
        f.viscous[0] >> f.viscous[1];
    const double k = t / 0.1;
    if (std::abs(k - std::round(k)) < 1e-6) byIndex[std::llround(k)] = f;
  }
  return byIndex;
}

// The taps against OpenFOAM's own pressure force on an asymmetric case (the agent displaced to
// y = 0.4, then moving to -0.3): tap i sits at theta_i = 2 pi i / 200 counter-clockwise from the
// upstream stagnation point, at (-cos theta_i, -sin theta_i) D/2 from the centre, so the
// pressure force per unit span is sum_i p_i (cos theta_i, sin theta_i) (D/2) (2 pi / 200). A
// clockwise numbering would flip the lift, a wrong angle origin or normalisation would show in
// both components. Measured: within 0.05% of the forces function object's pressure part (the
// taps interpolate between the 64 wall faces); bound 0.3%. The samples' Cd and Cl are the total
// force, whose viscous part (measured 14-22% of the drag over t = 2-3) a missing wall-shear term
// would remove: bound 5-45%.
TEST(TwoCylinderRun, TapPressuresIntegrateToOpenFoamsPressureForce) {
  const CaseConfig config = configFrom(R"({
    "endTime": 3, "writeInterval": 3,
    "agent": { "y0": 0.4, "commands": [[1.5, 2.5, -0.3]] } })");
  const fs::path caseDir = writeTestCase(config);
  addForces(caseDir, "agent", "(6 0 0)");
  simulateCase(caseDir, {});
  const MergedSamples merged = samplesOf(caseDir);
  ASSERT_EQ(merged.samples.size(), 30u);
  const auto forces = forcesAtSamples(caseDir, "agent");
  const double pi = std::acos(-1.0), dA = 0.5 * 2 * pi / 200;
  double liftChecked = 0;
  for (const Sample& s : merged.samples) {
    const long long k = std::llround(s.time / 0.1);
    ASSERT_TRUE(forces.count(k)) << "no forces at t = " << s.time;
    const PatchForces& f = forces.at(k);
    double fx = 0, fy = 0;
    for (int i = 0; i < 200; ++i) {
      const double theta = 2 * pi * i / 200;
      fx += s.p[size_t(i)] * std::cos(theta) * dA;
      fy += s.p[size_t(i)] * std::sin(theta) * dA;
    }
    const double scale = std::hypot(f.pressure[0], f.pressure[1]);
    // The driver's own integral (RL logs it as the pressure drag) is the same over 1/2 U^2 D.
    const PressureCoefficients fromTaps = pressureCoefficientsFromTaps(s.p);
    EXPECT_NEAR(fromTaps.cd, 2 * fx, 1e-9);
    EXPECT_NEAR(fromTaps.cl, 2 * fy, 1e-9);
    EXPECT_NEAR(fx, f.pressure[0], 3e-3 * scale) << "t = " << s.time;
    EXPECT_NEAR(fy, f.pressure[1], 3e-3 * scale) << "t = " << s.time;
    liftChecked = std::max(liftChecked, std::abs(f.pressure[1]));
    // The samples' coefficients are the total force over (1/2) U^2 D.
    EXPECT_NEAR(s.agentCd, 2 * f.total[0], 1e-6 * std::max(1.0, std::abs(s.agentCd)));
    EXPECT_NEAR(s.agentCl, 2 * f.total[1], 1e-6 * std::max(1.0, std::abs(s.agentCl)));
    if (s.time > 2 - 1e-9) {
      const double share = f.viscous[0] / f.total[0];
      EXPECT_GT(share, 0.05) << "viscous share of the drag at t = " << s.time;
      EXPECT_LT(share, 0.45) << "viscous share of the drag at t = " << s.time;
    }
  }
  EXPECT_GT(liftChecked, 0.1) << "the case has no lift to tell the tap direction by";
}

// A run killed mid-way and started again continues from the last written time: the merged
// samples have no gap and no duplicate and match those of an uninterrupted run. OpenFOAM's
// overset restart is not bit-exact: measured, the first sample after the restart differs by
// 2e-4 in Cd and 1.3e-3 in p (a nearly uniform pressure offset), decaying to ~1e-5 within a
// time unit, hence the tolerances (a wrong restart time or a lost step differs by far more).
TEST(TwoCylinderRun, ResumeAfterKillContinuesWithoutGapOrDuplicate) {
  const std::string configText = R"({ "endTime": 2.5, "writeInterval": 1,
    "agent": { "commands": [[0.2, 1.8, 0.6]] } })";
  const CaseConfig config = configFrom(configText);

  // Reference: uninterrupted.
  const fs::path reference = testing::testCaseDir().string() + ".reference";
  fs::remove_all(reference);
  writeCase(config, reference, defaultCaseWriterOptions());
  simulateCase(reference, {});
  const MergedSamples expected = samplesOf(reference);
  ASSERT_EQ(expected.samples.size(), 25u);

  // Interrupted: the driver (and with it the solver) is killed after t = 1.5.
  const fs::path caseDir = writeTestCase(config);
  ChildProcess driver =
      ChildProcess::start({PERCEPTFOAM_DRIVER_EXECUTABLE, "simulate", "--case", caseDir.string()},
                          caseDir.string(), {}, (caseDir / "log.driver").string());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  const fs::path samplesDir = caseDir / "postProcessing" / "agentTaps";
  while (true) {
    if (fs::exists(samplesDir)) {
      const MergedSamples sofar = samplesOf(caseDir);
      if (!sofar.samples.empty() && sofar.samples.back().time > 1.55) break;
    }
    ASSERT_TRUE(driver.poll().running()) << tailOfFile((caseDir / "log.driver").string(), 20);
    ASSERT_LT(std::chrono::steady_clock::now(), deadline);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  driver.signalGroup(SIGKILL);
  driver.waitFor(-1);
  // The solver dies with the driver (its parent-death signal): nothing writes into the case now.
  // Waited for as an event (the process gone), with a generous limit, not a fixed sleep.
  testing::waitUntil([&] { return !testing::solverIn(caseDir); }, 60,
                     "the killed driver's solver to end (an orphan solver runs on)");
  EXPECT_NEAR(latestWrittenTime(caseDir), 1.0, 1e-12);

  simulateCase(caseDir, {});
  const MergedSamples resumed = samplesOf(caseDir);
  EXPECT_GE(resumed.files.size(), 2u);  // samples of the killed run and of the restart
  ASSERT_EQ(resumed.samples.size(), expected.samples.size());
  EXPECT_TRUE(resumed.gaps.empty());
  bool same = resumed.samples.size() == expected.samples.size() && resumed.gaps.empty();
  for (std::size_t i = 0; i < expected.samples.size(); ++i) {
    const Sample& a = expected.samples[i];
    const Sample& b = resumed.samples[i];
    // Bit-equal before the restart time, within the restart's documented tolerance after it.
    same = same && std::abs(a.agentCd - b.agentCd) <= (a.time < 1.0 + 1e-9 ? 0.0 : 1e-3);
    EXPECT_NEAR(a.time, b.time, 1e-12);
    EXPECT_NEAR(a.agentY, b.agentY, 1e-12);
    EXPECT_NEAR(a.agentCd, b.agentCd, a.time < 1.0 + 1e-9 ? 1e-12 : 1e-3) << "t = " << a.time;
    for (std::size_t tap = 0; tap < a.p.size(); tap += 20) {
      EXPECT_NEAR(a.p[tap], b.p[tap], a.time < 1.0 + 1e-9 ? 1e-12 : 5e-3)
          << "t = " << a.time << " tap " << tap;
    }
  }
  recordFault("driver SIGKILL mid-data-set (simulate resumed)", 1, same ? 1 : 0, same ? 0 : 1);
}

// Tap geometry: on a single fixed cylinder (no kick, so the early flow is symmetric) the
// time-mean pressure peaks at tap 0, the upstream stagnation point, with Cp near 1, and is
// symmetric about the stream axis (tap i mirrors tap 200 - i).
TEST(SingleCylinderRun, StagnationAtTapZeroAndSymmetricAboutTheAxis) {
  const CaseConfig config = configFrom(R"({ "geometry": "singleCylinder", "endTime": 4,
    "writeInterval": 4, "startupKick": { "enabled": false } })");
  const fs::path caseDir = writeTestCase(config);
  simulateCase(caseDir, {});
  const MergedSamples merged = samplesOf(caseDir);
  ASSERT_EQ(merged.samples.size(), 40u);
  std::vector<double> mean(200, 0.0);
  int n = 0;
  for (const Sample& s : merged.samples) {
    if (s.time < 2.0 - 1e-9) continue;  // impulsive start-up
    EXPECT_TRUE(std::isnan(s.obstacleCd));
    for (int i = 0; i < 200; ++i) mean[i] += s.p[i];
    ++n;
  }
  for (double& m : mean) m /= n;
  const auto [minIt, maxIt] = std::minmax_element(mean.begin(), mean.end());
  // No wall face centre lies at theta = 0 (they sit at +-2.8 deg), so taps 0 and +-1 interpolate
  // between the same two faces and are equal to round-off in a symmetric flow.
  const long argmax = maxIt - mean.begin();
  EXPECT_TRUE(argmax <= 1 || argmax == 199) << "pressure maximum at tap " << argmax;
  EXPECT_GE(mean[0], *maxIt - 1e-4 * (*maxIt - *minIt)) << "tap 0 is not at the maximum";
  // Cp = (p - p_inf) / (0.5 U^2); the outlet holds p = 0, so p_inf is small but not zero:
  // p(0) alone is within a broad band round the stagnation value 0.5.
  EXPECT_GT(2 * mean[0], 0.9);
  EXPECT_LT(2 * mean[0], 1.3);
  const double range = *maxIt - *minIt;
  for (int i = 1; i < 100; ++i) {
    EXPECT_NEAR(mean[i], mean[200 - i], 1e-3 * range) << "tap " << i;
  }
  // The rear (tap 100) sits in the wake, far below the stagnation pressure.
  EXPECT_LT(mean[100], mean[0] - 0.5 * range);
}

// The same case decomposed on two ranks (mpirun -np 2): the function object gathers the wall
// values of both ranks, and the motion function moves every rank's part of the disc alike. The
// parallel overset stencil differs slightly from the serial one (OpenFOAM v1912), so forces and
// pressures agree closely but not exactly (measured: Cd within 0.6%).
TEST(TwoCylinderRun, SamplesInParallelMatchSerial) {
  const CaseConfig config = configFrom(R"({ "endTime": 1, "writeInterval": 1,
    "agent": { "commands": [[0.2, 0.8, 0.4]] } })");
  const fs::path caseDir = writeTestCase(config);
  meshCase(caseDir);
  std::ofstream(caseDir / "system" / "decomposeParDict")
      << "FoamFile { version 2.0; format ascii; class dictionary; object decomposeParDict; }\n"
         "numberOfSubdomains 2;\nmethod hierarchical;\ncoeffs { n (2 1 1); }\n";
  ChildProcess parallel = ChildProcess::start(
      {"/bin/sh", "-c",
       ". ./caseEnvironment && decomposePar -force > log.decomposePar 2>&1 && mpirun "
       "--allow-run-as-root --oversubscribe -np 2 overPimpleDyMFoam -parallel"},
      caseDir.string(), {}, (caseDir / "log.parallel").string());
  const ProcessStatus status = *parallel.waitFor(600);
  ASSERT_TRUE(status.succeeded()) << tailOfFile((caseDir / "log.parallel").string(), 30);
  const MergedSamples inParallel = samplesOf(caseDir);
  fs::rename(caseDir / "postProcessing", caseDir / "postProcessing.parallel");

  simulateCase(caseDir, {});
  const MergedSamples serial = samplesOf(caseDir);
  ASSERT_EQ(inParallel.samples.size(), 10u);
  ASSERT_EQ(serial.samples.size(), 10u);
  for (std::size_t i = 0; i < serial.samples.size(); ++i) {
    const Sample& a = serial.samples[i];
    const Sample& b = inParallel.samples[i];
    EXPECT_NEAR(a.time, b.time, 1e-12);
    ASSERT_EQ(b.p.size(), 200u);
    EXPECT_NEAR(a.agentY, b.agentY, 1e-9);
    EXPECT_NEAR(a.obstacleY, b.obstacleY, 1e-9);
    EXPECT_NEAR(a.agentCd, b.agentCd, 0.02 * std::abs(a.agentCd)) << "t = " << a.time;
    EXPECT_NEAR(a.obstacleCd, b.obstacleCd, 0.02 * std::abs(a.obstacleCd)) << "t = " << a.time;
    // The pressure level of the impulsive start-up differs by up to ~0.06 between the two runs
    // (measured); the distribution round the cylinder agrees to ~0.004.
    const double meanA = std::accumulate(a.p.begin(), a.p.end(), 0.0) / 200;
    const double meanB = std::accumulate(b.p.begin(), b.p.end(), 0.0) / 200;
    for (std::size_t tap = 0; tap < 200; ++tap) {
      EXPECT_NEAR(a.p[tap] - meanA, b.p[tap] - meanB, 0.01) << "t = " << a.time << " tap " << tap;
    }
  }
}

// ---- commanded motion: bad input --------------------------------------------------------------

TEST(CommandedMotion, InvalidCommandStopsTheSolverNamingFileAndLine) {
  const fs::path caseDir = writeTestCase(configFrom(R"({ "endTime": 1 })"));
  std::ofstream(caseDir / "commands" / "agent.txt", std::ios::app) << "0 0.2 0.8 1.5\n";
  try {
    simulateCase(caseDir, {});
    FAIL() << "a command with yTarget 1.5 was accepted";
  } catch (const SolverError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("agent.txt:3"), std::string::npos) << message;
    EXPECT_NE(message.find("yTarget out of the allowed range"), std::string::npos) << message;
  }
}

TEST(CommandedMotion, MissingCommandFileFailsClearly) {
  const fs::path caseDir = writeTestCase(configFrom(R"({ "endTime": 1 })"));
  fs::remove(caseDir / "commands" / "obstacle.txt");
  try {
    simulateCase(caseDir, {});
    FAIL() << "the run started without its obstacle command file";
  } catch (const SolverError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("obstacle.txt does not exist"), std::string::npos) << message;
  }
}

// OpenFOAM only warns when a function object fails to load; the driver must not run on blind.
TEST(CommandedMotion, SamplerThatFailsToLoadStopsTheRun) {
  const fs::path caseDir = writeTestCase(configFrom(R"({ "endTime": 5 })"));
  const fs::path controlDict = caseDir / "system" / "controlDict";
  std::string text = readAll(controlDict);
  text.replace(text.find("$tapPatch"), 9, "noSuchPatch");
  std::ofstream(controlDict) << text;
  try {
    simulateCase(caseDir, {});
    FAIL() << "the run went on without its pressure taps";
  } catch (const SolverError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("did not load"), std::string::npos) << message;
    EXPECT_NE(message.find("no wall patch named noSuchPatch"), std::string::npos) << message;
  }
}

// ---- coupling ---------------------------------------------------------------------------------

CaseConfig coupledConfig(double commandTimeout = 120) {
  return configFrom(R"({ "endTime": 100, "writeInterval": 100,
    "agent": { "waitForCommands": true, "commandTimeout": )" +
                    std::to_string(commandTimeout) + " } }");
}

TEST(Coupling, LiveMovesReachTheirTargetsWithoutRestart) {
  const fs::path caseDir = writeTestCase(coupledConfig());
  SolverRunOptions options;
  options.stallTimeout = 120;
  OpenFoamEnvironment environment(caseDir, options);
  EXPECT_TRUE(environment.reset().empty());

  const std::vector<Sample> first = environment.step({0.5, 1.0});
  ASSERT_EQ(first.size(), 10u);
  EXPECT_NEAR(first.front().time, 0.1, 1e-9);
  EXPECT_NEAR(first.back().time, 1.0, 1e-9);
  EXPECT_NEAR(first.back().agentY, 0.5, 1e-9);
  EXPECT_NEAR(first[4].agentY, 0.25, 1e-9);  // t = 0.5, halfway
  const int solverPid = environment.solverPid();
  ASSERT_GT(solverPid, 0);

  // A learner that takes its time: the solver must wait at t = 1.0 rather than run on. Without the
  // pause the next command can arrive before the solver asks for it, and there is nothing to see.
  std::this_thread::sleep_for(std::chrono::seconds(5));

  // 0.75 rounds up to 0.8: moves end on sample times.
  const std::vector<Sample> second = environment.step({-0.3, 0.75});
  ASSERT_EQ(second.size(), 8u);
  EXPECT_NEAR(second.back().time, 1.8, 1e-9);
  EXPECT_NEAR(second.back().agentY, -0.3, 1e-9);
  EXPECT_NEAR(environment.time(), 1.8, 1e-9);
  EXPECT_DOUBLE_EQ(environment.agentY(), -0.3);
  EXPECT_EQ(environment.solverPid(), solverPid);  // the same solver process ran both moves
  environment.close();

  // The solver waited at the end of the first move instead of running past it.
  EXPECT_NE(
      readAll(caseDir / "log.overPimpleDyMFoam").find("commandedMotion: waiting for a command"),
      std::string::npos);
}

// An RL episode ends with a saved state: the solver writes its fields at the move's end and stops
// (writeAndStop), the next move restarts it from them. Returning to that state later (a resume, or
// an episode redone after a crash) must give the very same samples, since both continue from the
// same files.
TEST(Coupling, SavedStateRestartsTheSameWayEveryTime) {
  const fs::path caseDir = writeTestCase(coupledConfig());
  SolverRunOptions options;
  options.stallTimeout = 120;
  OpenFoamEnvironment environment(caseDir, options);
  environment.reset();
  environment.step({0.3, 0.6});
  AgentMove save{-0.2, 0.6};
  save.saveStateAfter = true;
  const std::vector<Sample> beforeSave = environment.step(save);
  ASSERT_EQ(beforeSave.size(), 6u);
  EXPECT_NEAR(environment.time(), 1.2, 1e-9);
  EXPECT_EQ(environment.solverPid(), -1);  // it wrote t = 1.2 and stopped
  EXPECT_NEAR(latestWrittenTime(caseDir), 1.2, 1e-9);
  EXPECT_FALSE(fs::exists(caseDir / "commands" / "stop.txt"));

  const std::vector<Sample> first = environment.step({0.4, 0.5});
  ASSERT_EQ(first.size(), 5u);
  EXPECT_NEAR(first.front().time, 1.3, 1e-9);
  EXPECT_EQ(environment.solverStarts(), 2);

  // Back to t = 1.2 with another environment object (as a resumed driver would).
  environment.close();
  OpenFoamEnvironment resumed(caseDir, options);
  resumed.restoreState(1.2);
  EXPECT_NEAR(resumed.time(), 1.2, 1e-9);
  EXPECT_DOUBLE_EQ(resumed.agentY(), -0.2);
  const std::vector<Sample> again = resumed.step({0.4, 0.5});
  ASSERT_EQ(again.size(), first.size());
  for (size_t k = 0; k < first.size(); ++k) {
    EXPECT_EQ(again[k].time, first[k].time);
    EXPECT_EQ(again[k].agentCd, first[k].agentCd) << "sample " << k;
    EXPECT_EQ(again[k].p, first[k].p) << "sample " << k;
  }
  resumed.close();
  EXPECT_EQ(parseCommandFile((caseDir / "commands" / "agent.txt").string()).size(), 3u);

  // A time with no saved state is refused, naming it.
  OpenFoamEnvironment wrong(caseDir, options);
  try {
    wrong.restoreState(0.6);
    FAIL() << "restoreState(0.6) should have thrown";
  } catch (const SolverError& error) {
    EXPECT_NE(std::string(error.what()).find("no saved state at t = 0.6"), std::string::npos)
        << error.what();
  }
}

TEST(Coupling, SolverWaitingForACommandThatNeverComesTimesOut) {
  const fs::path caseDir = writeTestCase(coupledConfig(/*commandTimeout=*/2));
  OpenFoamEnvironment environment(caseDir);
  environment.reset();
  environment.step({0.2, 0.5});
  // No next command: after commandTimeout (2 wall s) the solver gives up and exits. Waited for as
  // that event, with a generous limit.
  testing::waitUntil([&] { return !testing::solverIn(caseDir); }, 120,
                     "the solver to give up (commandTimeout)");
  try {
    environment.step({0.0, 0.5});
    FAIL() << "the solver did not time out";
  } catch (const SolverError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("no command covers t = "), std::string::npos) << message;
    EXPECT_NE(message.find("commandTimeout"), std::string::npos) << message;
  }
}

TEST(Coupling, KilledSolverIsReportedWithItsLog) {
  const fs::path caseDir = writeTestCase(coupledConfig());
  OpenFoamEnvironment environment(caseDir);
  environment.reset();
  environment.step({0.2, 0.3});
  ASSERT_GT(environment.solverPid(), 0);
  ::kill(environment.solverPid(), SIGKILL);
  try {
    environment.step({0.0, 0.5});
    FAIL() << "a killed solver went unnoticed";
  } catch (const SolverError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("signal 9"), std::string::npos) << message;
    EXPECT_NE(message.find("log.overPimpleDyMFoam"), std::string::npos) << message;
  }
}

TEST(Coupling, HungSolverIsStoppedAfterTheStallTimeout) {
  const fs::path caseDir = writeTestCase(coupledConfig());
  OpenFoamEnvironment environment(caseDir);
  environment.reset();
  environment.step({0.2, 0.3});  // start-up, with the default (generous) stall timeout
  environment.setStallTimeout(3);
  ::kill(environment.solverPid(), SIGSTOP);
  try {
    environment.step({0.0, 0.5});
    FAIL() << "a stopped solver went unnoticed";
  } catch (const SolverError& e) {
    EXPECT_NE(std::string(e.what()).find("hung?"), std::string::npos) << e.what();
  }
}

// ---- gen-case -------------------------------------------------------------------------------

// Every dictionary gen-case writes parses with OpenFOAM's own reader, for both geometries.
TEST(GenCase, GeneratedDictionariesParseWithFoamDictionary) {
  for (const char* geometry : {"twoCylinder", "singleCylinder"}) {
    const fs::path caseDir = testing::testCaseDir().string() + "." + geometry;
    fs::remove_all(caseDir);
    writeCase(configFrom(std::string(R"({ "geometry": ")") + geometry + "\" }"), caseDir,
              defaultCaseWriterOptions());
    for (const char* dict :
         {"system/controlDict", "system/fvSchemes", "system/fvSolution", "system/blockMeshDict",
          "system/blockMeshDict.obstacleDisc", "system/blockMeshDict.agentDisc",
          "system/createPatchDict", "system/setFieldsDict", "system/caseParameters",
          "constant/dynamicMeshDict", "constant/transportProperties", "0.orig/U", "0.orig/p",
          "0.orig/pointDisplacement", "0.orig/zoneID"}) {
      ChildProcess check = ChildProcess::start(
          {"/bin/sh", "-c", ". ./caseEnvironment && foamDictionary -expand " + std::string(dict)},
          caseDir.string(), {}, (caseDir / "log.foamDictionary").string());
      const ProcessStatus status = *check.waitFor(-1);
      EXPECT_TRUE(status.succeeded()) << geometry << " " << dict << ": "
                                      << tailOfFile((caseDir / "log.foamDictionary").string(), 10);
    }
    const std::string dynamicMeshDict = readAll(caseDir / "constant" / "dynamicMeshDict");
    EXPECT_EQ(dynamicMeshDict.find("agentZone") != std::string::npos,
              std::string(geometry) == "twoCylinder");
  }
}

}  // namespace
}  // namespace perceptfoam
