// The validation report: the reference values of each case, the table as Markdown and JSON, and
// the files and figures of a run.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>

#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/process.hpp"
#include "driver/stages/validation.hpp"

namespace perceptfoam {

std::string fixedDigits(double value, int digits) {
  if (!std::isfinite(value)) return "-";
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Up to `digits` significant digits: dt 0.0111111 rather than 0.011111111111111112.
std::string significant(double value, int digits) {
  if (!std::isfinite(value)) return "-";
  char text[64];
  std::snprintf(text, sizeof text, "%.*g", digits, value);
  return text;
}

std::string percent(std::optional<double> value) {
  if (!value || !std::isfinite(*value)) return "-";
  char text[64];
  std::snprintf(text, sizeof text, "%+.1f%%", 100 * *value);
  return text;
}

nlohmann::json optionalJson(std::optional<double> value) {
  return value && std::isfinite(*value) ? nlohmann::json(*value) : nlohmann::json();
}

nlohmann::json finiteJson(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json();
}

}  // namespace

std::optional<double> ValidationQuantity::relativeError() const {
  if (!paper || !std::isfinite(measured)) return std::nullopt;
  return (measured - *paper) / *paper;
}

std::optional<bool> ValidationQuantity::meetsTarget() const {
  const std::optional<double> error = relativeError();
  if (!error || !tolerance) return std::nullopt;
  return std::fabs(*error) <= *tolerance;
}

std::vector<ValidationQuantity> referenceQuantities(const std::string& caseName,
                                                    const WakeStatistics& s) {
  const std::string williamson = "Williamson ";
  if (caseName == "cylinder100") {
    return {{"mean Cd", s.cdMean, 1.342, "1.383, 1.350, 1.400, 1.420", 0.03},
            {"Cl amplitude", s.clAmplitude, 0.344, "0.350, 0.339, 0.340, 0.290", 0.10},
            {"St", s.strouhal, 0.167, williamson + "0.166", 0.03}};
  }
  if (caseName == "cylinder80") {
    return {{"mean Cd", s.cdMean, std::nullopt, "", std::nullopt},
            {"Cl amplitude", s.clAmplitude, std::nullopt, "", std::nullopt},
            {"St", s.strouhal, 0.153, williamson + "0.15", 0.03}};
  }
  if (caseName == "cylinder150") {
    return {{"mean Cd", s.cdMean, std::nullopt, "", std::nullopt},
            {"Cl amplitude", s.clAmplitude, std::nullopt, "", std::nullopt},
            {"St", s.strouhal, 0.183, williamson + "0.183", 0.03}};
  }
  if (caseName == "oscillating") {
    return {{"Cl amplitude", s.clAmplitude, 0.91, "0.97 (Su), 0.95 (Hurlbut)", 0.10},
            {"mean Cd", s.cdMean, 1.71, "1.70 (Su), 1.68 (Hurlbut)", 0.05},
            {"St (lift)", s.strouhal, std::nullopt, "", std::nullopt}};
  }
  if (caseName == "convergence") {
    return {{"mean Cd", s.cdMean, std::nullopt, "", std::nullopt},
            {"Cl amplitude", s.clAmplitude, std::nullopt, "", std::nullopt},
            {"St", s.strouhal, std::nullopt, "", std::nullopt}};
  }
  throw ConfigError("validate: unknown case '" + caseName + "'");
}

std::string validationTableMarkdown(const ValidationReport& report) {
  std::string md =
      "| case | preset | cells | dt | run (transient) | periods | wall s (per unit) | quantity | "
      "measured | paper | literature | vs paper | target | met |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const ValidationCaseResult& c : report.cases) {
    const double perUnit = c.duration > 0 ? c.wallSeconds / c.duration : kNaN;
    const std::string head =
        "| " + c.name + " | " + c.preset + " | " + std::to_string(c.cells) + " | " +
        significant(c.deltaT, 6) + (c.ddtScheme == "Euler" ? "" : " " + c.ddtScheme) + " | " +
        fixedDigits(c.duration, 1) + " (" + fixedDigits(c.stats.transient, 1) + ") | " +
        std::to_string(c.stats.periods) + " | " + fixedDigits(c.wallSeconds, 0) + " (" +
        fixedDigits(perUnit, 1) + ") | ";
    for (const ValidationQuantity& q : c.quantities) {
      const std::optional<bool> met = q.meetsTarget();
      md += head + q.name + " | " + fixedDigits(q.measured, 4) + " | " +
            (q.paper ? fixedDigits(*q.paper, 3) : "-") + " | " +
            (q.literature.empty() ? "-" : q.literature) + " | " + percent(q.relativeError()) +
            " | " + (q.tolerance ? "±" + fixedDigits(100 * *q.tolerance, 0) + "%" : "-") + " | " +
            (met ? (*met ? "yes" : "no") : "-") + " |\n";
    }
  }
  if (report.convergence) {
    const ConvergenceSummary& v = *report.convergence;
    md += "\nMesh convergence (agent cylinder, two fixed cylinders 6 D apart): mean Cd " +
          fixedDigits(v.coarseCd, 4) + " (" + v.coarsePreset + ") vs " + fixedDigits(v.fineCd, 4) +
          " (" + v.finePreset + "), " + percent(v.relativeDifferenceCd()) + "; Cl amplitude " +
          fixedDigits(v.coarseCl, 4) + " vs " + fixedDigits(v.fineCl, 4) + ", " +
          percent(v.relativeDifferenceCl()) + " (relative to " + v.finePreset + ").\n";
  }
  md +=
      "\nMean Cd and the Cl amplitude (mean over periods of (max - min) / 2) are taken over whole "
      "lift periods (Cl up-crossing to up-crossing) after the transient; St = f D / U from the FFT "
      "peak of Cl (Hann window, 8x zero padding, parabolic interpolation), the up-crossing "
      "frequency as a cross-check (in the JSON). Wall time: the solver's, all runs of the case.\n";
  return md;
}

nlohmann::json validationTableJson(const ValidationReport& report) {
  nlohmann::json cases = nlohmann::json::array();
  for (const ValidationCaseResult& c : report.cases) {
    nlohmann::json quantities = nlohmann::json::array();
    for (const ValidationQuantity& q : c.quantities) {
      const std::optional<bool> met = q.meetsTarget();
      quantities.push_back({{"name", q.name},
                            {"measured", finiteJson(q.measured)},
                            {"paper", optionalJson(q.paper)},
                            {"literature", q.literature},
                            {"relativeError", optionalJson(q.relativeError())},
                            {"tolerance", optionalJson(q.tolerance)},
                            {"meetsTarget", met ? nlohmann::json(*met) : nlohmann::json()}});
    }
    cases.push_back({{"name", c.name},
                     {"description", c.description},
                     {"preset", c.preset},
                     {"Re", c.Re},
                     {"cells", c.cells},
                     {"deltaT", c.deltaT},
                     {"ddtScheme", c.ddtScheme},
                     {"duration", c.duration},
                     {"wallSeconds", c.wallSeconds},
                     {"wallSecondsPerUnit", c.duration > 0 ? c.wallSeconds / c.duration : 0.0},
                     {"body", c.body},
                     {"statistics", toJson(c.stats)},
                     {"quantities", quantities},
                     {"extra", c.extra}});
  }
  nlohmann::json json = {
      {"format", "perceptfoam validation v1"}, {"cases", cases}, {"manifest", report.manifest}};
  if (report.convergence) {
    const ConvergenceSummary& v = *report.convergence;
    json["convergence"] = {{"coarsePreset", v.coarsePreset},
                           {"finePreset", v.finePreset},
                           {"coarseCdMean", finiteJson(v.coarseCd)},
                           {"fineCdMean", finiteJson(v.fineCd)},
                           {"coarseClAmplitude", finiteJson(v.coarseCl)},
                           {"fineClAmplitude", finiteJson(v.fineCl)},
                           {"relativeDifferenceCd", finiteJson(v.relativeDifferenceCd())},
                           {"relativeDifferenceCl", finiteJson(v.relativeDifferenceCl())}};
  }
  return json;
}

void writeValidationOutputs(const ValidationReport& report, const ValidationOptions& options) {
  namespace fs = std::filesystem;
  const fs::path mdFile = options.outDir / "validation.md";
  std::ofstream(mdFile) << "# PerceptFoam solver validation (docs/paper.md section 8)\n\n"
                        << validationTableMarkdown(report);
  writeJsonAtomically((options.outDir / "validation.json").string(), validationTableJson(report));
  writeJsonAtomically((options.outDir / "manifest.json").string(), report.manifest);
  std::cerr << "validate: wrote " << mdFile.string() << " and validation.json" << std::endl;

  if (options.plots) {
    const std::string script = std::string(PERCEPTFOAM_SOURCE_DIR) + "/tools/plot_validation.py";
    const std::string log = (options.outDir / "plot.log").string();
    ChildProcess plot =
        ChildProcess::start({"/usr/bin/python3", script, options.outDir.string()}, "", {}, log);
    const std::optional<ProcessStatus> status = plot.waitFor(600);
    if (!status || !status->succeeded()) {
      std::cerr << "validate: warning: " << script << " failed; figures missing (see " << log
                << "):\n"
                << tailOfFile(log, 10) << std::endl;
    } else {
      std::cerr << "validate: figures in " << (options.outDir / "figures").string() << std::endl;
    }
  }
}

}  // namespace perceptfoam
