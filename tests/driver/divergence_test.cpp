// The divergence check on samples (driver/openfoam_environment.hpp): what a blown-up flow looks
// like, and what it does not (a single-cylinder case's NaN obstacle columns).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "driver/fluid/openfoam_environment.hpp"

namespace perceptfoam {
namespace {

Sample healthy() {
  Sample s;
  s.time = 3.1;
  s.agentCd = 0.8, s.agentCl = 0.1, s.obstacleCd = 1.3, s.obstacleCl = -0.3;
  s.p.assign(200, 0.4);
  return s;
}

TEST(Divergence, AHealthySampleAndASingleCylinderSamplePass) {
  EXPECT_FALSE(divergenceIn(healthy()));
  Sample single = healthy();
  single.obstacleCd = single.obstacleCl = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(divergenceIn(single)) << *divergenceIn(single);
}

TEST(Divergence, NonFiniteOrAbsurdValuesAreNamed) {
  Sample s = healthy();
  s.agentCd = std::numeric_limits<double>::quiet_NaN();
  ASSERT_TRUE(divergenceIn(s));
  EXPECT_EQ(*divergenceIn(s), "agent Cd = nan at t = 3.1");
  s = healthy();
  s.agentCl = -1452.5;
  EXPECT_NE(divergenceIn(s)->find("agent Cl = -1452.5"), std::string::npos);
  s = healthy();
  s.obstacleCd = 250;
  EXPECT_NE(divergenceIn(s)->find("obstacle Cd = 250"), std::string::npos);
  s = healthy();
  s.p[17] = std::numeric_limits<double>::infinity();
  EXPECT_NE(divergenceIn(s)->find("tap 17 pressure"), std::string::npos);
  s = healthy();
  s.p[3] = 2000;
  EXPECT_NE(divergenceIn(s)->find("tap 3 pressure = 2000"), std::string::npos);
}

// A solver log's floating-point exception: the trap's stack trace or the shell's message, never
// the banner line that says trapping is on (a solver cancelled at start-up ends near it; this
// was taken for a divergence once, in the slurm scancel test under load).
TEST(FloatingPointException, TheTrapsTraceCountsTheBannerDoesNot) {
  const std::filesystem::path log =
      std::filesystem::temp_directory_path() / "perceptfoam_fpe_test.log";
  const auto write = [&](const std::string& text) { std::ofstream(log) << text; };
  const std::string banner =
      "Build  : v1912\nsigStopAtWriteNow : Enabling termination on SIGTERM\n"
      "trapFpe: Floating point exception trapping enabled (FOAM_SIGFPE).\n"
      "Create time\nStarting time loop\nTime = 2.02\n";
  write(banner);
  EXPECT_FALSE(floatingPointExceptionIn(log));
  write(banner +
        "#0  Foam::error::printStack(Foam::Ostream&) at ??:?\n"
        "#1  Foam::sigFpe::sigHandler(int) at ??:?\n#2  ? in /lib/libc.so.6\n");
  EXPECT_TRUE(floatingPointExceptionIn(log));
  write(banner + "Floating point exception (core dumped)\n");
  EXPECT_TRUE(floatingPointExceptionIn(log));
  std::filesystem::remove(log);
}

}  // namespace
}  // namespace perceptfoam
