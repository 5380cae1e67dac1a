// Wake statistics of force-coefficient histories (the validation suite, docs/paper.md section 8).
//
// The signals are uniformly sampled (every 0.1 time units in our data files). All estimators work
// on whole shedding periods after a stated transient:
//
//  - the periods are delimited by the upward zero crossings of the lift (Cl - mean Cl), located
//    by linear interpolation between samples; the averaging window runs from the first to the
//    last up-crossing after `transient`, so it holds an integer number of periods;
//  - mean Cd (and mean Cl) is the time average over that window (trapezoidal rule, the window's
//    ends interpolated), so a partial period never biases it;
//  - the Cl amplitude is the mean over the periods of (max - min) / 2 within each period, i.e.
//    the paper's "max Cl" of a zero-mean lift oscillation; clMax is the largest Cl in the window;
//  - the shedding frequency is reported from the spectrum: the peak of the Hann-windowed,
//    zero-padded FFT of Cl over the window, refined by parabolic interpolation of the log
//    magnitude of the three bins round the peak. The zero-crossing estimate (periods / window
//    length) is computed alongside as a cross-check; St = f D / U with D = U = 1.
//
// A window with no whole period (a short run) still gives time averages over [transient, end],
// with `periods` = 0 and the period-based fields NaN, so short CI runs can check the machinery.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <vector>

namespace perceptfoam {

class SignalError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// Time average of x(t) over [t0, t1] (trapezoidal rule, linear interpolation at the ends).
// t must be strictly increasing, t0 < t1 within [t.front(), t.back()]; throws SignalError.
double timeAverage(const std::vector<double>& t, const std::vector<double>& x, double t0,
                   double t1);

// Times of the upward crossings of `level` by x(t) (linear interpolation), at or after `from`.
std::vector<double> upCrossings(const std::vector<double>& t, const std::vector<double>& x,
                                double level, double from);

struct Spectrum {
  std::vector<double> frequency;  // cycles per time unit, 0 .. Nyquist
  std::vector<double> amplitude;  // single-sided amplitude (a sine of amplitude a gives ~a)
};

// Single-sided amplitude spectrum of x (uniform spacing dt, mean removed, Hann window,
// zero-padded to at least `padFactor` times the length, rounded up to a power of two).
Spectrum amplitudeSpectrum(const std::vector<double>& x, double dt, int padFactor = 8);

// Frequency of the largest spectral peak above `minFrequency` (excludes the residual DC leakage),
// refined by parabolic interpolation of the log amplitude. Throws SignalError if x is too short.
double spectralPeakFrequency(const std::vector<double>& x, double dt, double minFrequency = 0.0);

struct WakeStatistics {
  double transient = 0;    // time discarded at the start
  double windowStart = 0;  // averaging window (first to last Cl up-crossing)
  double windowEnd = 0;
  int periods = 0;                // whole lift periods in the window
  double cdMean = 0;              // time-averaged drag
  double clMean = 0;              // time-averaged lift
  double clAmplitude = 0;         // mean over periods of (max - min) / 2 of Cl
  double clMax = 0;               // largest Cl in the window
  double cdAmplitude = 0;         // mean over periods of (max - min) / 2 of Cd
  double frequencyFft = 0;        // lift frequency, FFT peak (reported)
  double frequencyCrossings = 0;  // lift frequency, up-crossings (cross-check)
  double strouhal = 0;            // frequencyFft * D / U (D = U = 1)
  double strouhalCrossings = 0;
  std::vector<double> periodCdMean;       // per period (to judge convergence)
  std::vector<double> periodClAmplitude;  // per period
};

// Statistics of one cylinder's Cd(t), Cl(t) after `transient` (see the top of this file).
// Throws SignalError for mismatched or too short inputs or a transient beyond the end.
WakeStatistics wakeStatistics(const std::vector<double>& t, const std::vector<double>& cd,
                              const std::vector<double>& cl, double transient);

nlohmann::json toJson(const WakeStatistics& stats);

}  // namespace perceptfoam
