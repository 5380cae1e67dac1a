// `driver validate`: the solver validation suite of docs/paper.md section 8 (the paper's Appendix
// A), run on the project's own case template and mesh presets through the same gen-case + simulate
// code.
//
//   cylinder80, cylinder100, cylinder150  single fixed cylinder at Re 80 / 100 / 150:
//                                         mean Cd, Cl amplitude, St (signal_stats.hpp)
//   oscillating                           single cylinder at Re 100 oscillating along the stream,
//                                         x = 0.14 D sin(2 pi f t), f = 2 x the shedding frequency
//                                         measured in cylinder100 (or --oscillation-frequency);
//                                         moved by the plugin's commandedMotion along (1 0 0),
//                                         combined with the y start-up kick by OpenFOAM's
//                                         multiMotion
//   convergence                           two fixed tandem cylinders (6 D), agent Cd/Cl on two
//                                         presets (--preset and the next finer one by default)
//
// Every case starts with the template's start-up kick (a 0.3 D up-and-back bump of the cylinder
// over t in [0, 6]) so shedding starts at once. Each case is OUT/<case>/ (resumable: run the same
// command again after a kill); the results are OUT/validation.md, OUT/validation.json (with the
// manifest) and, from tools/plot_validation.py, OUT/figures/*.png.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "driver/core/executor.hpp"
#include "driver/core/signal_stats.hpp"
#include "driver/fluid/case_config.hpp"
#include "driver/fluid/case_writer.hpp"

namespace perceptfoam {

// One compared quantity: measured value, the paper's value, the literature's and the target.
struct ValidationQuantity {
  std::string name;                 // "mean Cd", "Cl amplitude", "St"
  double measured = 0;              // NaN when it could not be estimated (no whole period)
  std::optional<double> paper;      // the paper's value, if it gives one
  std::string literature;           // the literature values as the paper quotes them
  std::optional<double> tolerance;  // relative target against the paper (0.03 = 3%)

  std::optional<double> relativeError() const;  // (measured - paper) / paper
  std::optional<bool> meetsTarget() const;
};

struct ValidationCaseResult {
  std::string name;         // cylinder100, oscillating, convergence-small, ...
  std::string description;  // one line
  std::string preset;
  double Re = 100;
  long cells = 0;
  double deltaT = 0;
  std::string ddtScheme = "Euler";  // time scheme (the table's dt column names it if not Euler)
  double duration = 0;              // simulated time units
  double wallSeconds = 0;           // solver wall time, all runs of the case together
  std::string body = "agent";       // whose forces: the tapped cylinder
  WakeStatistics stats;
  std::vector<ValidationQuantity> quantities;
  nlohmann::json extra = nlohmann::json::object();  // e.g. the oscillation's frequency
};

// The mesh-convergence comparison of two presets (the same two-cylinder case).
struct ConvergenceSummary {
  std::string coarsePreset, finePreset;
  double coarseCd = 0, fineCd = 0, coarseCl = 0, fineCl = 0;
  double relativeDifferenceCd() const { return (coarseCd - fineCd) / fineCd; }
  double relativeDifferenceCl() const { return (coarseCl - fineCl) / fineCl; }
};

struct ValidationReport {
  std::vector<ValidationCaseResult> cases;
  std::optional<ConvergenceSummary> convergence;
  nlohmann::json manifest = nlohmann::json::object();
};

// The paper's and the literature's values for a case (docs/paper.md section 8), as quantities whose
// `measured` is still to be filled in from `stats`.
std::vector<ValidationQuantity> referenceQuantities(const std::string& caseName,
                                                    const WakeStatistics& stats);

// A validation case's folder, made ready to run `config`: written when absent; extended when it
// holds the same case with an earlier end; refused (std::runtime_error naming the folder and the
// existing config) when it holds another case. Fields added to the config since the folder was
// written count at their defaults, so older folders stay resumable.
void prepareValidationCase(const std::filesystem::path& caseDir, const CaseConfig& config,
                           const CaseWriterOptions& writerOptions);

// The Markdown table (one row per case and quantity, then the convergence lines) and the JSON of
// the same numbers (plus per-case statistics and the manifest).
std::string validationTableMarkdown(const ValidationReport& report);
// `value` with `digits` decimals, "-" when not finite (the table's and the progress lines' form).
std::string fixedDigits(double value, int digits);
nlohmann::json validationTableJson(const ValidationReport& report);

struct ValidationOptions {
  std::filesystem::path outDir;
  std::vector<std::string> cases{"cylinder80", "cylinder100", "cylinder150", "oscillating",
                                 "convergence"};
  std::string preset = "small";
  std::vector<std::string> convergencePresets;  // empty: preset and the next finer one
  double duration = 150;                        // simulated units of each case
  std::optional<double> transient;              // discarded start; default duration / 2
  std::optional<double> oscillationFrequency;   // default: 2 x cylinder100's measured frequency
  std::optional<double> maxCourant;             // every case's Courant limit; default: config's
  std::optional<std::string> ddtScheme;         // every case's time scheme; default: Euler
  // Restart (OpenFOAM write) interval of a new case; default min(10, duration). An existing case
  // keeps the interval it was made with.
  std::optional<double> restartInterval;
  int jobs = 1;  // cases watched side by side (local: one serial solver per core)
  double stallTimeout = 600;
  // Where the solvers run; on SLURM each case is one job (not an array: the oscillating case
  // needs cylinder100's measured frequency first).
  ExecutorConfig executor;
  bool plots = true;  // run tools/plot_validation.py
  std::vector<std::string> commandLine;
};
// OUT/validation.md, validation.json, manifest.json and (options.plots) the figures
// (tools/plot_validation.py, its log in OUT/plot.log).
void writeValidationOutputs(const ValidationReport& report, const ValidationOptions& options);

// The case config of one validation run (what `gen-case` gets): preset, geometry, Re, the suite's
// duration, its restart interval and, when set, its Courant limit.
nlohmann::json validationCaseConfig(const ValidationOptions& options, const std::string& preset,
                                    const std::string& geometry, double Re);

// Wake statistics of one case folder's tapped cylinder over [from, to] (to <= 0: the last sample),
// from the solver's sample files (postProcessing/agentTaps/*/samples.dat), so it works on a run
// that is still going: a long run can be judged, and the shedding frequency handed on, before it
// ends. Throws std::runtime_error naming the folder when it has no samples or too few in the
// window.
WakeStatistics caseWakeStatistics(const std::filesystem::path& caseDir, double from, double to);

// The case names of the suite, checked (throws ConfigError for an unknown one).
std::vector<std::string> validationCaseNames(const std::vector<std::string>& requested);

// Runs (or resumes) the chosen cases, writes OUT/validation.{md,json} and the figures, and
// returns the report. Throws std::runtime_error listing the cases that failed.
ValidationReport runValidation(const ValidationOptions& options);

}  // namespace perceptfoam
