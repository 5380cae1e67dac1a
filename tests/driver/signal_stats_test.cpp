// The wake estimators of the validation suite on synthetic signals with known answers.
#include "driver/core/signal_stats.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace perceptfoam {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<double> times(double dt, double end) {
  std::vector<double> t;
  for (long i = 1; double(i) * dt <= end + 1e-9; ++i) t.push_back(double(i) * dt);
  return t;
}

// A Karman-street-like pair: Cl at f with a 3rd harmonic, Cd at 2f, both with a decaying start-up.
struct Synthetic {
  std::vector<double> t, cd, cl;
};
Synthetic wake(double f, double cdMean, double clAmp, double end, double phase = 0.4) {
  Synthetic s;
  s.t = times(0.1, end);
  for (double t : s.t) {
    const double startUp = std::exp(-t / 5.0);
    s.cl.push_back(clAmp * (1 + 2 * startUp) * std::sin(2 * kPi * f * t + phase));
    s.cd.push_back(cdMean + 0.8 * startUp + 0.01 * std::sin(4 * kPi * f * t + 2 * phase));
  }
  return s;
}

TEST(TimeAverage, ExactForLinearAndWholePeriods) {
  const std::vector<double> t = times(0.1, 20);
  std::vector<double> linear, sine;
  for (double s : t) {
    linear.push_back(3 * s + 1);
    sine.push_back(std::sin(2 * kPi * s / 4));
  }
  EXPECT_NEAR(timeAverage(t, linear, 2.05, 13.37), 3 * (2.05 + 13.37) / 2 + 1, 1e-12);
  EXPECT_NEAR(timeAverage(t, sine, 1.0, 17.0), 0.0, 1e-3);
}

TEST(UpCrossings, FindsTheZerosOfASine) {
  const std::vector<double> t = times(0.1, 30);
  std::vector<double> x;
  for (double s : t) x.push_back(std::sin(2 * kPi * (s - 0.33) / 6.0));
  const std::vector<double> c = upCrossings(t, x, 0.0, 1.0);
  ASSERT_EQ(c.size(), 4u);  // 6.33, 12.33, 18.33, 24.33 (0.33 is before `from`)
  for (std::size_t k = 0; k < c.size(); ++k) EXPECT_NEAR(c[k], 0.33 + 6.0 * double(k + 1), 2e-3);
}

TEST(Spectrum, SineAmplitudeAndInterpolatedPeak) {
  for (double f : {0.153, 0.167, 0.1834, 0.31}) {
    std::vector<double> x;
    for (double t : times(0.1, 60)) x.push_back(0.3 * std::sin(2 * kPi * f * t) + 1.0);
    EXPECT_NEAR(spectralPeakFrequency(x, 0.1), f, 2e-4 * f) << f;
    const Spectrum s = amplitudeSpectrum(x, 0.1);
    double peak = 0;
    for (double a : s.amplitude) peak = std::max(peak, a);
    EXPECT_NEAR(peak, 0.3, 0.01);  // Hann window, padded: the peak bin is near the line
  }
}

TEST(WakeStatistics, RecoversMeanAmplitudeAndStrouhalAfterTheTransient) {
  const double f = 0.1667, cd = 1.342, cl = 0.344;
  const Synthetic s = wake(f, cd, cl, 200);
  const WakeStatistics w = wakeStatistics(s.t, s.cd, s.cl, 60);
  EXPECT_GE(w.windowStart, 60);
  EXPECT_LE(w.windowEnd, 200);
  EXPECT_EQ(w.periods, int(std::floor((w.windowEnd - w.windowStart) * f + 0.5)));
  EXPECT_GE(w.periods, 22);
  // the start-up terms left after t = 60 (exp(-12) ~ 6e-6) are below these tolerances
  EXPECT_NEAR(w.cdMean, cd, 1e-4);
  EXPECT_NEAR(w.clAmplitude, cl, 1e-3 * cl);
  EXPECT_NEAR(w.clMax, cl, 2e-3 * cl);
  EXPECT_NEAR(w.cdAmplitude, 0.01, 5e-4);
  EXPECT_NEAR(w.clMean, 0.0, 1e-3);
  EXPECT_NEAR(w.strouhal, f, 1e-3 * f);
  EXPECT_NEAR(w.strouhalCrossings, f, 1e-3 * f);
  ASSERT_EQ(w.periodCdMean.size(), std::size_t(w.periods));
  for (double v : w.periodClAmplitude) EXPECT_NEAR(v, cl, 2e-3 * cl);
  const nlohmann::json j = toJson(w);
  EXPECT_EQ(j.at("periods"), w.periods);
  EXPECT_NE(j.at("strouhalMethod").get<std::string>().find("FFT"), std::string::npos);
}

TEST(WakeStatistics, TheTransientIsExcluded) {
  // Keeping the start-up (transient 0) biases the mean drag; discarding it does not.
  const Synthetic s = wake(0.15, 1.3, 0.3, 120);
  EXPECT_GT(wakeStatistics(s.t, s.cd, s.cl, 0).cdMean - 1.3, 0.005);
  EXPECT_NEAR(wakeStatistics(s.t, s.cd, s.cl, 50).cdMean, 1.3, 1e-3);
}

TEST(WakeStatistics, HarmonicsAndANonZeroMeanLiftDoNotMoveTheFundamental) {
  std::vector<double> t = times(0.1, 150), cd, cl;
  for (double s : t) {
    cd.push_back(1.5);
    cl.push_back(0.05 + 0.9 * std::sin(2 * kPi * 0.16 * s) + 0.2 * std::sin(2 * kPi * 0.48 * s));
  }
  const WakeStatistics w = wakeStatistics(t, cd, cl, 20);
  EXPECT_NEAR(w.strouhal, 0.16, 2e-4);
  EXPECT_NEAR(w.strouhalCrossings, 0.16, 2e-4);
  EXPECT_NEAR(w.clMean, 0.05, 2e-3);
}

TEST(WakeStatistics, NoWholePeriodGivesTimeAveragesOnly) {
  const Synthetic s = wake(0.15, 1.3, 0.3, 5);
  const WakeStatistics w = wakeStatistics(s.t, s.cd, s.cl, 2);
  EXPECT_EQ(w.periods, 0);
  EXPECT_DOUBLE_EQ(w.windowStart, 2);
  EXPECT_DOUBLE_EQ(w.windowEnd, 5);
  EXPECT_NEAR(w.cdMean, timeAverage(s.t, s.cd, 2, 5), 1e-12);
  EXPECT_TRUE(std::isnan(w.strouhal));
  EXPECT_TRUE(std::isnan(w.clAmplitude));
  EXPECT_TRUE(toJson(w).at("strouhal").is_null());
}

TEST(WakeStatistics, BadInputIsRejectedClearly) {
  const Synthetic s = wake(0.15, 1.3, 0.3, 20);
  std::vector<double> shortCd(s.cd.begin(), s.cd.end() - 1);
  EXPECT_THROW(wakeStatistics(s.t, shortCd, s.cl, 1), SignalError);
  try {
    wakeStatistics(s.t, s.cd, s.cl, 25);
    FAIL();
  } catch (const SignalError& e) {
    EXPECT_NE(std::string(e.what()).find("transient 25 reaches the end"), std::string::npos)
        << e.what();
  }
  std::vector<double> t = s.t;
  t[5] = t[4];
  try {
    wakeStatistics(t, s.cd, s.cl, 1);
    FAIL();
  } catch (const SignalError& e) {
    EXPECT_NE(std::string(e.what()).find("time must increase strictly"), std::string::npos);
  }
  EXPECT_THROW(timeAverage(s.t, s.cd, 5, 30), SignalError);
}

}  // namespace
}  // namespace perceptfoam
