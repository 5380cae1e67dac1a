#include "driver/core/signal_stats.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <string>

#include "driver/core/numbers.hpp"

namespace perceptfoam {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void checkSeries(const std::vector<double>& t, const std::vector<double>& x, const char* what) {
  if (t.size() != x.size()) {
    throw SignalError(std::string(what) + ": time has " + std::to_string(t.size()) +
                      " samples but the signal has " + std::to_string(x.size()));
  }
  if (t.size() < 2) throw SignalError(std::string(what) + ": need at least 2 samples");
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (!(t[i] > t[i - 1])) {
      throw SignalError(std::string(what) + ": time must increase strictly (sample " +
                        std::to_string(i) + ": " + formatNumber(t[i - 1]) + " then " +
                        formatNumber(t[i]) + ")");
    }
  }
}

// x at time s by linear interpolation (s within [t.front(), t.back()]).
double interpolate(const std::vector<double>& t, const std::vector<double>& x, double s) {
  auto it = std::upper_bound(t.begin(), t.end(), s);
  if (it == t.begin()) return x.front();
  if (it == t.end()) return x.back();
  const std::size_t i = std::size_t(it - t.begin());
  const double w = (s - t[i - 1]) / (t[i] - t[i - 1]);
  return x[i - 1] + w * (x[i] - x[i - 1]);
}

// Extreme of the parabola through three equally spaced samples around x1 (x1 itself when flat).
double parabolicExtreme(double x0, double x1, double x2) {
  const double curvature = x0 - 2 * x1 + x2;
  return curvature != 0 ? x1 - (x0 - x2) * (x0 - x2) / (8 * curvature) : x1;
}

// (max - min) / 2 of x over [a, b], the ends interpolated; an extreme at an interior sample is
// refined by parabolic interpolation through its neighbours (removes the sampling bias of the
// peak: ~0.3% of the amplitude at 10 samples per unit and St 0.17).
double halfRange(const std::vector<double>& t, const std::vector<double>& x, double a, double b) {
  double lo = std::min(interpolate(t, x, a), interpolate(t, x, b));
  double hi = std::max(interpolate(t, x, a), interpolate(t, x, b));
  std::size_t iLo = 0, iHi = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] > a && t[i] < b) {
      if (x[i] < lo) lo = x[i], iLo = i;
      if (x[i] > hi) hi = x[i], iHi = i;
    }
  }
  if (iHi > 0 && iHi + 1 < t.size()) hi = parabolicExtreme(x[iHi - 1], x[iHi], x[iHi + 1]);
  if (iLo > 0 && iLo + 1 < t.size()) lo = parabolicExtreme(x[iLo - 1], x[iLo], x[iLo + 1]);
  return 0.5 * (hi - lo);
}

void fft(std::vector<std::complex<double>>& a) {
  const std::size_t n = a.size();
  for (std::size_t i = 1, j = 0; i < n; ++i) {
    std::size_t bit = n >> 1;
    for (; j & bit; bit >>= 1) j ^= bit;
    j ^= bit;
    if (i < j) std::swap(a[i], a[j]);
  }
  for (std::size_t len = 2; len <= n; len <<= 1) {
    const double angle = -2 * M_PI / double(len);
    const std::complex<double> step(std::cos(angle), std::sin(angle));
    for (std::size_t i = 0; i < n; i += len) {
      std::complex<double> w(1);
      for (std::size_t k = 0; k < len / 2; ++k) {
        const std::complex<double> u = a[i + k], v = a[i + k + len / 2] * w;
        a[i + k] = u + v;
        a[i + k + len / 2] = u - v;
        w *= step;
      }
    }
  }
}

}  // namespace

double timeAverage(const std::vector<double>& t, const std::vector<double>& x, double t0,
                   double t1) {
  checkSeries(t, x, "timeAverage");
  if (!(t0 < t1) || t0 < t.front() - 1e-12 || t1 > t.back() + 1e-12) {
    throw SignalError("timeAverage: window [" + formatNumber(t0) + ", " + formatNumber(t1) +
                      "] must be non-empty and within the samples [" + formatNumber(t.front()) +
                      ", " + formatNumber(t.back()) + "]");
  }
  double integral = 0, prevT = t0, prevX = interpolate(t, x, t0);
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] <= t0) continue;
    if (t[i] >= t1) break;
    integral += 0.5 * (x[i] + prevX) * (t[i] - prevT);
    prevT = t[i];
    prevX = x[i];
  }
  integral += 0.5 * (interpolate(t, x, t1) + prevX) * (t1 - prevT);
  return integral / (t1 - t0);
}

std::vector<double> upCrossings(const std::vector<double>& t, const std::vector<double>& x,
                                double level, double from) {
  checkSeries(t, x, "upCrossings");
  std::vector<double> crossings;
  for (std::size_t i = 1; i < t.size(); ++i) {
    const double a = x[i - 1] - level, b = x[i] - level;
    if (a < 0 && b >= 0) {
      const double tc = t[i - 1] + (t[i] - t[i - 1]) * (-a) / (b - a);
      if (tc >= from) crossings.push_back(tc);
    }
  }
  return crossings;
}

Spectrum amplitudeSpectrum(const std::vector<double>& x, double dt, int padFactor) {
  if (x.size() < 4) throw SignalError("amplitudeSpectrum: need at least 4 samples");
  if (!(dt > 0)) throw SignalError("amplitudeSpectrum: dt must be > 0");
  const std::size_t n = x.size();
  double mean = 0;
  for (double v : x) mean += v;
  mean /= double(n);
  std::size_t padded = 1;
  while (padded < n * std::size_t(std::max(1, padFactor))) padded <<= 1;
  std::vector<std::complex<double>> a(padded, 0.0);
  double windowSum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double w = n > 1 ? 0.5 - 0.5 * std::cos(2 * M_PI * double(i) / double(n - 1)) : 1.0;
    windowSum += w;
    a[i] = (x[i] - mean) * w;
  }
  fft(a);
  Spectrum s;
  const std::size_t half = padded / 2;
  for (std::size_t k = 0; k <= half; ++k) {
    s.frequency.push_back(double(k) / (double(padded) * dt));
    s.amplitude.push_back((k == 0 ? 1.0 : 2.0) * std::abs(a[k]) / windowSum);
  }
  return s;
}

double spectralPeakFrequency(const std::vector<double>& x, double dt, double minFrequency) {
  const Spectrum s = amplitudeSpectrum(x, dt);
  std::size_t best = 0;
  for (std::size_t k = 1; k + 1 < s.frequency.size(); ++k) {
    if (s.frequency[k] < minFrequency) continue;
    if (best == 0 || s.amplitude[k] > s.amplitude[best]) best = k;
  }
  if (best == 0) throw SignalError("spectralPeakFrequency: no spectral line above the minimum");
  const double a = std::log(std::max(s.amplitude[best - 1], 1e-300));
  const double b = std::log(std::max(s.amplitude[best], 1e-300));
  const double c = std::log(std::max(s.amplitude[best + 1], 1e-300));
  const double denominator = a - 2 * b + c;
  const double shift = denominator < 0 ? 0.5 * (a - c) / denominator : 0.0;
  return (double(best) + shift) * (s.frequency[1] - s.frequency[0]);
}

WakeStatistics wakeStatistics(const std::vector<double>& t, const std::vector<double>& cd,
                              const std::vector<double>& cl, double transient) {
  checkSeries(t, cd, "wakeStatistics (Cd)");
  checkSeries(t, cl, "wakeStatistics (Cl)");
  if (!(transient < t.back())) {
    throw SignalError("wakeStatistics: the transient " + formatNumber(transient) +
                      " reaches the end of the samples (t = " + formatNumber(t.back()) + ")");
  }
  WakeStatistics s;
  s.transient = transient;
  const double from = std::max(transient, t.front());
  const double level = timeAverage(t, cl, from, t.back());
  const std::vector<double> crossings = upCrossings(t, cl, level, from);
  s.periods = crossings.size() >= 2 ? int(crossings.size()) - 1 : 0;
  if (s.periods == 0) {
    // No whole period: plain time averages over what is left after the transient.
    s.windowStart = from;
    s.windowEnd = t.back();
    s.cdMean = timeAverage(t, cd, from, t.back());
    s.clMean = level;
    s.clAmplitude = s.cdAmplitude = s.frequencyFft = s.frequencyCrossings = s.strouhal =
        s.strouhalCrossings = kNaN;
    s.clMax = -std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (t[i] >= from) s.clMax = std::max(s.clMax, cl[i]);
    }
    return s;
  }
  s.windowStart = crossings.front();
  s.windowEnd = crossings.back();
  s.cdMean = timeAverage(t, cd, s.windowStart, s.windowEnd);
  s.clMean = timeAverage(t, cl, s.windowStart, s.windowEnd);
  double clSum = 0, cdSum = 0;
  for (int p = 0; p < s.periods; ++p) {
    const double a = crossings[std::size_t(p)], b = crossings[std::size_t(p) + 1];
    const double clAmp = halfRange(t, cl, a, b);
    s.periodClAmplitude.push_back(clAmp);
    s.periodCdMean.push_back(timeAverage(t, cd, a, b));
    clSum += clAmp;
    cdSum += halfRange(t, cd, a, b);
  }
  s.clAmplitude = clSum / s.periods;
  s.cdAmplitude = cdSum / s.periods;
  s.clMax = -std::numeric_limits<double>::infinity();
  std::vector<double> window;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] >= s.windowStart && t[i] <= s.windowEnd) {
      s.clMax = std::max(s.clMax, cl[i]);
      window.push_back(cl[i]);
    }
  }
  s.frequencyCrossings = s.periods / (s.windowEnd - s.windowStart);
  const double dt = (t.back() - t.front()) / double(t.size() - 1);
  s.frequencyFft = window.size() >= 8
                       ? spectralPeakFrequency(window, dt, 0.5 / (s.windowEnd - s.windowStart))
                       : kNaN;
  s.strouhal = s.frequencyFft;  // f D / U with D = U = 1
  s.strouhalCrossings = s.frequencyCrossings;
  return s;
}

nlohmann::json toJson(const WakeStatistics& s) {
  auto number = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  return {{"transient", s.transient},
          {"windowStart", s.windowStart},
          {"windowEnd", s.windowEnd},
          {"periods", s.periods},
          {"cdMean", number(s.cdMean)},
          {"clMean", number(s.clMean)},
          {"clAmplitude", number(s.clAmplitude)},
          {"clMax", number(s.clMax)},
          {"cdAmplitude", number(s.cdAmplitude)},
          {"frequencyFft", number(s.frequencyFft)},
          {"frequencyCrossings", number(s.frequencyCrossings)},
          {"strouhal", number(s.strouhal)},
          {"strouhalCrossings", number(s.strouhalCrossings)},
          {"strouhalMethod",
           "FFT peak of Cl (Hann window, 8x zero padding, parabolic interpolation of the log "
           "amplitude) over whole periods; cross-check: Cl up-crossings"},
          {"periodCdMean", s.periodCdMean},
          {"periodClAmplitude", s.periodClAmplitude}};
}

}  // namespace perceptfoam
