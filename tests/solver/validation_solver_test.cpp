// The validation suite on the real solver, as short as CI allows: the machinery (gen-case,
// simulate, estimators, table, figures, resume), not converged wake statistics.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <map>

#include "driver/core/dataset.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/process.hpp"
#include "driver/core/signal_stats.hpp"
#include "driver/fluid/case_writer.hpp"
#include "driver/fluid/openfoam_environment.hpp"
#include "driver/fluid/simulate.hpp"
#include "driver/stages/validation.hpp"
#include "tests/driver/test_util.hpp"
#include "tests/solver/solver_test_support.hpp"

namespace perceptfoam {
namespace {

using perceptfoam::testing::testCaseDir;
namespace fs = std::filesystem;

TEST(Validation, ShortSingleAndOscillatingCylinderRunsGiveATable) {
  ValidationOptions options;
  options.outDir = testCaseDir();
  options.cases = {"cylinder100", "oscillating"};
  options.preset = "small";
  options.duration = 3;
  options.transient = 1;                // the impulsive start's drag spike is over by t = 1
  options.oscillationFrequency = 0.33;  // about twice the small mesh's shedding frequency
  const ValidationReport report = runValidation(options);
  ASSERT_EQ(report.cases.size(), 2u);

  const ValidationCaseResult& fixed = report.cases[0];
  EXPECT_EQ(fixed.name, "cylinder100");
  EXPECT_EQ(fixed.cells, 8256);
  EXPECT_DOUBLE_EQ(fixed.deltaT, 0.02);
  EXPECT_NEAR(fixed.duration, 3, 1e-9);
  EXPECT_GT(fixed.wallSeconds, 0);
  // No whole shedding period in 3 units: the estimator falls back to the time average over
  // [1, 3], which for a cylinder after the start-up lies in a broad physical band.
  EXPECT_EQ(fixed.stats.periods, 0);
  EXPECT_GT(fixed.stats.cdMean, 1.0);
  EXPECT_LT(fixed.stats.cdMean, 2.0);
  EXPECT_TRUE(std::isnan(fixed.stats.strouhal));

  // The in-line oscillation x = 0.14 sin(2 pi 0.33 t) adds the added-mass force, about
  // +-2 (1 + Ca) (pi / 4) A (2 pi f)^2 ~ +-1.9 in Cd: a swing the fixed cylinder does not have.
  const ValidationCaseResult& moving = report.cases[1];
  EXPECT_EQ(moving.name, "oscillating");
  EXPECT_DOUBLE_EQ(moving.extra.at("frequency").get<double>(), 0.33);
  auto swing = [&](const std::string& name) {
    const DataSet data = readDataSet((options.outDir / name / "samples.h5").string());
    double lo = 1e9, hi = -1e9;
    for (std::size_t i = 0; i < data.size(); ++i) {
      if (data.time[i] < 1 - 1e-9) continue;
      lo = std::min(lo, data.agentCd[i]);
      hi = std::max(hi, data.agentCd[i]);
    }
    return hi - lo;
  };
  EXPECT_LT(swing("cylinder100"), 0.5);
  EXPECT_GT(swing("oscillating"), 1.5);

  for (const char* file : {"validation.md", "validation.json", "manifest.json"}) {
    EXPECT_TRUE(fs::exists(options.outDir / file)) << file;
  }
  for (const char* figure : {"cylinder100.png", "oscillating.png", "mesh_cylinder100.png"}) {
    EXPECT_TRUE(fs::exists(options.outDir / "figures" / figure))
        << figure << ": see " << (options.outDir / "plot.log").string();
  }

  // The gallery command takes the suite's figures and lists the mesh-convergence figure, which
  // this run does not make, as missing.
  const fs::path gallery = options.outDir / "gallery";
  ASSERT_TRUE(captureOutput({"/usr/bin/python3",
                             std::string(PERCEPTFOAM_SOURCE_DIR) + "/tools/make_figures.py",
                             "--out", gallery.string(), "--validation", options.outDir.string()},
                            300)
                  .has_value())
      << "tools/make_figures.py failed";
  const std::string readme = readText((gallery / "README.md").string());
  EXPECT_NE(readme.find("](validation_cylinder100.png)"), std::string::npos) << readme;
  EXPECT_TRUE(fs::exists(gallery / "validation_oscillating.png")) << readme;
  EXPECT_NE(readme.find("- `validation_convergence.png`: no --validation folder has"),
            std::string::npos)
      << readme;

  // Running the same command again resumes: nothing is re-simulated (no log of either case
  // grows, no time folder appears), the numbers are the same.
  auto logSizes = [&] {
    std::map<std::string, std::uintmax_t> sizes;
    for (const char* name : {"cylinder100", "oscillating"})
      for (const fs::directory_entry& entry : fs::directory_iterator(options.outDir / name))
        if (entry.path().filename().string().rfind("log.", 0) == 0 || entry.is_directory())
          sizes[entry.path().string()] = entry.is_directory() ? 0 : entry.file_size();
    return sizes;
  };
  options.plots = false;
  const auto before = logSizes();
  const ValidationReport again = runValidation(options);
  EXPECT_EQ(logSizes(), before) << "the second run simulated again";
  EXPECT_DOUBLE_EQ(again.cases[0].stats.cdMean, fixed.stats.cdMean);

  // A shorter duration in the same folder is refused instead of mixing runs.
  options.duration = 2;
  EXPECT_THROW(runValidation(options), std::runtime_error);
  EXPECT_NE(readJsonFile((options.outDir / "validation.json").string()).at("cases").size(), 0u)
      << "a run whose every case failed must not replace the earlier table";

  // A longer one runs the case on from its end (t = 3, its restart interval) to t = 6: the
  // solver restarts there with the extended end, and the samples join without a gap.
  options.cases = {"cylinder100"};
  options.duration = 6;
  options.transient = 3;
  const ValidationReport longer = runValidation(options);
  ASSERT_EQ(longer.cases.size(), 1u);
  EXPECT_NEAR(longer.cases[0].duration, 6, 1e-9);
  const DataSet extended = readDataSet((options.outDir / "cylinder100" / "samples.h5").string());
  ASSERT_EQ(extended.size(), 60u);
  for (std::size_t i = 0; i < extended.size(); ++i) {
    ASSERT_NEAR(extended.time[i], 0.1 * double(i + 1), 1e-9) << i;
  }
  const DataSet first = readDataSet((options.outDir / "oscillating" / "samples.h5").string());
  EXPECT_EQ(first.size(), 30u);  // the case not named is left as it was
  EXPECT_GT(longer.cases[0].stats.cdMean, 1.0);
  EXPECT_LT(longer.cases[0].stats.cdMean, 2.0);
  EXPECT_TRUE(fs::exists(options.outDir / "cylinder100" / "3"));
  EXPECT_TRUE(fs::exists(options.outDir / "cylinder100" / "6"));
}

// Shedding on the real solver in ~2.5 min (label long): from the committed developed flow of the
// small single cylinder at Re 100 (data/states/small-cylinder100-t100.tar.xz, the t = 100 fields
// of the validation case's config), about three periods, against the long validation run of the
// same mesh (data/validation/small/cylinder100, 11 periods over t 75-150): t 101-124. Bands: St 1%,
// mean Cd 0.5%, Cl amplitude 2%, where the restart measured -0.02%, -0.007% and -0.05%. A missing
// viscous force (14-22% of the drag, TwoCylinderRun.TapPressuresIntegrateToOpenFoamsPressureForce),
// a wrong normalisation, the medium mesh's shedding (St +7%) or a changed time step fails them.
TEST(Shedding, ThreePeriodsFromTheDevelopedStateMatchTheLongRun) {
  const fs::path source = PERCEPTFOAM_SOURCE_DIR;
  const fs::path longRun = source / "data/validation/small/cylinder100";
  nlohmann::json config = readJsonFile((longRun / "perceptfoam.json").string()).at("config");
  config["endTime"] = 100.0;
  config["writeInterval"] = 4.0;  // 100 and the new end are restart times
  if (config["deltaT"].is_null()) config.erase("deltaT");
  const fs::path dir = testCaseDir();
  writeCase(parseCaseConfig(config, longRun.string()), dir, defaultCaseWriterOptions());
  meshCase(dir);
  const std::string unpack = "tar -xJf '" +
                             (source / "data/states/small-cylinder100-t100.tar.xz").string() +
                             "' -C '" + dir.string() + "'";
  ASSERT_EQ(std::system(unpack.c_str()), 0) << unpack;
  ASSERT_TRUE(fs::exists(dir / "100" / "U"));
  extendCase(dir, 124);
  simulateCase(dir, SimulateOptions{});

  const DataSet data = readDataSet((dir / "samples.h5").string());
  ASSERT_GT(data.size(), 0u);
  EXPECT_NEAR(data.time.front(), 100.1, 1e-9);  // it went on from the state, not from t = 0
  // One unit for the restart to settle (the fields are written at 10 digits).
  const WakeStatistics stats = wakeStatistics(data.time, data.agentCd, data.agentCl, 101);
  const nlohmann::json reference = readJsonFile((longRun / "validation-stats.json").string());
  const auto ref = [&](const char* name) { return reference.at(name).get<double>(); };
  EXPECT_GE(stats.periods, 2);
  const auto relative = [](double measured, double expected) { return measured / expected - 1; };
  EXPECT_NEAR(relative(stats.strouhalCrossings, ref("frequencyCrossings")), 0, 0.01);
  EXPECT_NEAR(relative(stats.cdMean, ref("cdMean")), 0, 0.005);
  EXPECT_NEAR(relative(stats.clAmplitude, ref("clAmplitude")), 0, 0.02);
  std::cout << "shedding: St " << stats.strouhalCrossings << " (long run "
            << ref("frequencyCrossings") << "), mean Cd " << stats.cdMean << " (" << ref("cdMean")
            << "), Cl amplitude " << stats.clAmplitude << " (" << ref("clAmplitude") << "), "
            << stats.periods << " periods\n";
}

}  // namespace
}  // namespace perceptfoam
