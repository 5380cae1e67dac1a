#include "driver/stages/validation.hpp"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <future>
#include <iostream>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "driver/core/dataset.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/numbers.hpp"
#include "driver/core/process.hpp"
#include "driver/core/sample_file.hpp"
#include "driver/fluid/case_writer.hpp"
#include "driver/fluid/openfoam_environment.hpp"
#include "driver/fluid/simulate.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;

namespace {

constexpr double kOscillationAmplitude = 0.14;  // D, docs/paper.md section 8

const std::vector<std::string>& allCaseNames() {
  static const std::vector<std::string> names = {"cylinder80", "cylinder100", "cylinder150",
                                                 "oscillating", "convergence"};
  return names;
}

// Solver wall time of a case from CASE/progress.jsonl: each run of `simulate` starts its wall
// clock at 0, so the total is the sum of the last value of every run.
double solverWallSeconds(const fs::path& caseDir) {
  std::ifstream in(caseDir / "progress.jsonl");
  double total = 0, last = 0;
  std::string line;
  while (std::getline(in, line)) {
    try {
      const double wall = nlohmann::json::parse(line).at("wallSeconds").get<double>();
      if (wall < last) total += last;
      last = wall;
    } catch (const std::exception&) {
      // a line cut off by a kill: skip it
    }
  }
  return total + last;
}

}  // namespace

void prepareValidationCase(const fs::path& caseDir, const CaseConfig& config,
                           const CaseWriterOptions& writerOptions) {
  const nlohmann::json wanted = toJson(config);
  if (fs::exists(caseDir / "perceptfoam.json")) {
    // A case made before solver.ddtScheme existed reads as Euler, which it ran.
    const nlohmann::json existingConfig = toJson(readCaseConfig(caseDir));
    // A longer --duration runs the same case on (its wake may not have settled yet); the case
    // keeps its restart interval.
    nlohmann::json sameLength = wanted;
    sameLength["endTime"] = existingConfig.at("endTime");
    sameLength["writeInterval"] = existingConfig.at("writeInterval");
    const double existingEnd = existingConfig.at("endTime").get<double>();
    if (existingConfig != sameLength || config.endTime < existingEnd - 1e-9) {
      throw std::runtime_error(
          caseDir.string() +
          " holds a case with another config (other --preset, a shorter --duration, "
          "--max-courant, --ddt-scheme or oscillation frequency?); remove it or choose another "
          "--out "
          "(existing: " +
          existingConfig.dump() + ")");
    }
    if (config.endTime > existingEnd + 1e-9) {
      std::cerr << "validate: extending " << caseDir.string()
                << " from t = " << formatNumber(existingEnd) << " to "
                << formatNumber(config.endTime) << std::endl;
      extendCase(caseDir, config.endTime);
    }
  } else {
    writeCase(config, caseDir, writerOptions);
  }
}

namespace {

struct Job {
  std::string name;  // folder under OUT
  std::string kind;  // cylinder80, ..., oscillating, convergence
  std::string description;
  nlohmann::json config;  // case config (oscillating: frequency added when known)
};

ValidationCaseResult runJob(const Job& job, const ValidationOptions& options, double transient) {
  const CaseConfig config = parseCaseConfig(job.config, "validate " + job.name);
  const fs::path caseDir = options.outDir / job.name;
  prepareValidationCase(caseDir, config, defaultCaseWriterOptions());
  SimulateOptions simulate;
  simulate.label = job.name;
  simulate.run.stallTimeout = options.stallTimeout;
  simulate.run.executor = options.executor;
  simulate.commandLine = options.commandLine;
  simulateCase(caseDir, simulate);

  const DataSet data = readDataSet((caseDir / "samples.h5").string());
  const nlohmann::json description = readJsonFile((caseDir / "perceptfoam.json").string());
  ValidationCaseResult result;
  result.name = job.name;
  result.description = job.description;
  result.preset = config.preset;
  result.Re = config.Re;
  result.cells = description.at("derived").at("cells").get<long>();
  result.deltaT = description.at("derived").at("deltaT").get<double>();
  result.ddtScheme = config.solver.ddtScheme;
  result.duration = data.size() ? data.time.back() : 0.0;
  result.wallSeconds = solverWallSeconds(caseDir);
  result.body = config.geometry == "twoCylinder" ? "agent (downstream)" : "cylinder";
  result.stats = wakeStatistics(data.time, data.agentCd, data.agentCl, transient);
  result.quantities = referenceQuantities(job.kind, result.stats);
  if (job.kind == "oscillating") {
    result.extra = {
        {"motion",
         "x = A sin(2 pi f t) by the plugin's commandedMotion along (1 0 0) "
         "(commands/obstacleInline.txt), added to the y start-up kick by OpenFOAM's multiMotion"},
        {"amplitude", config.obstacle.inlineAmplitude},
        {"frequency", config.obstacle.inlineFrequency}};
  }
  writeJsonAtomically((caseDir / "validation-stats.json").string(), toJson(result.stats));
  std::cerr << "validate: " << job.name << ": mean Cd " << fixedDigits(result.stats.cdMean, 4)
            << ", Cl amplitude " << fixedDigits(result.stats.clAmplitude, 4) << ", St "
            << fixedDigits(result.stats.strouhal, 4) << " over " << result.stats.periods
            << " periods" << std::endl;
  return result;
}

std::vector<std::string> convergencePresets(const ValidationOptions& options) {
  if (!options.convergencePresets.empty()) {
    if (options.convergencePresets.size() != 2) {
      throw ConfigError("validate: --convergence-presets needs exactly two presets (coarse,fine)");
    }
    for (const std::string& p : options.convergencePresets) meshPreset(p);
    if (options.convergencePresets[0] == options.convergencePresets[1]) {
      throw ConfigError("validate: --convergence-presets must name two different presets");
    }
    return options.convergencePresets;
  }
  const std::vector<MeshPreset>& presets = meshPresets();
  for (std::size_t i = 0; i < presets.size(); ++i) {
    if (presets[i].name == options.preset) {
      if (i + 1 < presets.size()) return {presets[i].name, presets[i + 1].name};
      return {presets[i - 1].name, presets[i].name};
    }
  }
  meshPreset(options.preset);  // throws naming the allowed presets
  return {};
}

}  // namespace

nlohmann::json validationCaseConfig(const ValidationOptions& options, const std::string& preset,
                                    const std::string& geometry, double Re) {
  nlohmann::json config = {
      {"preset", preset},
      {"geometry", geometry},
      {"Re", Re},
      {"endTime", options.duration},
      {"writeInterval", options.restartInterval.value_or(std::min(10.0, options.duration))},
      {"obstacle", {{"mode", "fixed"}}}};
  // Only when asked for, so that a default suite's case configs stay those of earlier runs.
  if (options.maxCourant) config["maxCourant"] = *options.maxCourant;
  if (options.ddtScheme) config["solver"] = {{"ddtScheme", *options.ddtScheme}};
  return config;
}

WakeStatistics caseWakeStatistics(const fs::path& caseDir, double from, double to) {
  const fs::path samplesDir = caseDir / "postProcessing" / SolverRunOptions{}.sampleFunction;
  const MergedSamples merged = readMergedSamples(samplesDir.string());
  std::vector<double> t, cd, cl;
  for (const Sample& s : merged.samples) {
    if (to > 0 && s.time > to + 1e-9) break;
    t.push_back(s.time);
    cd.push_back(s.agentCd);
    cl.push_back(s.agentCl);
  }
  if (t.empty()) throw std::runtime_error(samplesDir.string() + ": no samples (has the case run?)");
  if (!(from < t.back())) {
    throw std::runtime_error(caseDir.string() + ": --from " + formatNumber(from) +
                             " is not before the last sample used, t = " + formatNumber(t.back()));
  }
  return wakeStatistics(t, cd, cl, from);
}

std::vector<std::string> validationCaseNames(const std::vector<std::string>& requested) {
  std::set<std::string> chosen;
  for (const std::string& name : requested) {
    if (name == "all") {
      chosen.insert(allCaseNames().begin(), allCaseNames().end());
      continue;
    }
    bool known = false;
    for (const std::string& n : allCaseNames()) known = known || n == name;
    if (!known) {
      throw ConfigError("validate: unknown case '" + name +
                        "' (allowed: cylinder80, cylinder100, cylinder150, oscillating, "
                        "convergence, all)");
    }
    chosen.insert(name);
  }
  std::vector<std::string> ordered;  // suite order
  for (const std::string& n : allCaseNames()) {
    if (chosen.count(n)) ordered.push_back(n);
  }
  return ordered;
}

namespace {

// The options' own checks (the cases' configs are checked with the jobs); returns the transient.
double checkValidationOptions(const ValidationOptions& options) {
  if (options.outDir.empty()) throw ConfigError("validate: --out DIR is required");
  if (!(options.duration > 0)) {
    throw ConfigError("validate: --duration must be > 0 (got " + formatNumber(options.duration) +
                      ")");
  }
  const double transient = options.transient ? *options.transient : options.duration / 2;
  if (!(transient >= 0 && transient < options.duration)) {
    throw ConfigError("validate: --transient = " + formatNumber(transient) +
                      " must be in [0, duration = " + formatNumber(options.duration) + ")");
  }
  if (options.oscillationFrequency && !(*options.oscillationFrequency > 0)) {
    throw ConfigError("validate: --oscillation-frequency must be > 0");
  }
  if (options.maxCourant && !(*options.maxCourant > 0 && *options.maxCourant <= 1)) {
    throw ConfigError("validate: --max-courant = " + formatNumber(*options.maxCourant) +
                      " must be in (0, 1]");
  }
  if (options.restartInterval) {
    // Extending a case later needs its new end on a restart time, so the first end is one too.
    const double r = *options.restartInterval;
    const double writes = options.duration / r;
    if (!(r > 0 && r <= options.duration) ||
        std::fabs(writes - std::round(writes)) > 1e-9 * writes) {
      throw ConfigError("validate: --restart-interval = " + formatNumber(r) +
                        " must be in (0, duration = " + formatNumber(options.duration) +
                        "] and divide the duration");
    }
  }
  // The case config's own check (its field table) names the allowed time schemes; done here, not
  // only in the fail-early parse of the jobs below, so that the message names the option.
  if (options.ddtScheme)
    parseCaseConfig(validationCaseConfig(options, "small", "singleCylinder", 100),
                    "validate --ddt-scheme");
  meshPreset(options.preset);
  return transient;
}

// The cases asked for, with cylinder100 added when the oscillating case needs its frequency.
std::vector<std::string> validationCases(const ValidationOptions& options) {
  std::vector<std::string> names = validationCaseNames(options.cases);
  const bool wantOscillating = std::find(names.begin(), names.end(), "oscillating") != names.end();
  const bool needCylinder100 = wantOscillating && !options.oscillationFrequency;
  if (needCylinder100 && std::find(names.begin(), names.end(), "cylinder100") == names.end()) {
    std::cerr << "validate: the oscillating case needs cylinder100's shedding frequency; adding "
                 "cylinder100"
              << std::endl;
    names.insert(names.begin(), "cylinder100");
  }

  return names;
}

// The jobs, cylinder100 first (the oscillating case waits for its frequency), oscillating last;
// each job's case config checked before anything runs.
std::vector<Job> validationJobs(const std::vector<std::string>& names,
                                const ValidationOptions& options) {
  const bool wantOscillating = std::find(names.begin(), names.end(), "oscillating") != names.end();
  std::vector<Job> jobs;
  for (const std::string& name : names) {
    if (name.rfind("cylinder", 0) == 0) {
      const double Re = std::stod(name.substr(8));
      jobs.push_back({name, name, "single fixed cylinder, Re " + formatNumber(Re),
                      validationCaseConfig(options, options.preset, "singleCylinder", Re)});
    } else if (name == "convergence") {
      for (const std::string& preset : convergencePresets(options)) {
        jobs.push_back({"convergence-" + preset, "convergence",
                        "two fixed cylinders 6 D apart, Re 100, agent forces, preset " + preset,
                        validationCaseConfig(options, preset, "twoCylinder", 100)});
      }
    }
  }
  std::stable_partition(jobs.begin(), jobs.end(),
                        [](const Job& j) { return j.name == "cylinder100"; });
  if (wantOscillating) {
    jobs.push_back({"oscillating", "oscillating",
                    "single cylinder, Re 100, in-line oscillation A = 0.14 D at twice the "
                    "shedding frequency",
                    validationCaseConfig(options, options.preset, "singleCylinder", 100)});
  }
  for (Job& job : jobs) parseCaseConfig(job.config, "validate " + job.name);  // fail early

  return jobs;
}

// Every job's result (empty where it failed) and error message (empty where it ran).
struct JobOutcomes {
  std::vector<std::optional<ValidationCaseResult>> results;
  std::vector<std::string> errors;
};

// Runs the jobs on options.jobs threads. The oscillating case waits for cylinder100's shedding
// frequency (or takes --oscillation-frequency) and fails when cylinder100 did.
JobOutcomes runJobs(const std::vector<Job>& jobs, const ValidationOptions& options,
                    double transient) {
  std::promise<double> sheddingPromise;
  std::shared_future<double> sheddingFrequency = sheddingPromise.get_future().share();
  if (options.oscillationFrequency) sheddingPromise.set_value(*options.oscillationFrequency / 2);
  bool sheddingSet = bool(options.oscillationFrequency);
  std::mutex mutex;

  JobOutcomes out{std::vector<std::optional<ValidationCaseResult>>(jobs.size()),
                  std::vector<std::string>(jobs.size())};
  auto& results = out.results;
  auto& errors = out.errors;
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    for (std::size_t i = next++; i < jobs.size(); i = next++) {
      Job job = jobs[i];
      try {
        if (job.kind == "oscillating") {
          const double fs = sheddingFrequency.get();  // throws if cylinder100 failed
          job.config["obstacle"]["inlineAmplitude"] = kOscillationAmplitude;
          job.config["obstacle"]["inlineFrequency"] = 2 * fs;
        }
        results[i] = runJob(job, options, transient);
        if (job.name == "cylinder100" && !options.oscillationFrequency) {
          std::lock_guard<std::mutex> lock(mutex);
          const double f = results[i]->stats.frequencyFft;
          if (std::isfinite(f)) {
            sheddingPromise.set_value(f);
          } else {
            sheddingPromise.set_exception(std::make_exception_ptr(std::runtime_error(
                "cylinder100 has no whole shedding period after the transient, so the "
                "oscillation frequency is unknown (longer --duration, or "
                "--oscillation-frequency)")));
          }
          sheddingSet = true;
        }
      } catch (const std::exception& e) {
        errors[i] = job.name + ": " + e.what();
        std::cerr << "validate: " << errors[i] << std::endl;
        if (job.name == "cylinder100") {
          std::lock_guard<std::mutex> lock(mutex);
          if (!sheddingSet) {
            sheddingPromise.set_exception(std::make_exception_ptr(
                std::runtime_error("cylinder100 failed, so the oscillation frequency is unknown")));
            sheddingSet = true;
          }
        }
      }
    }
  };
  std::vector<std::thread> workers;
  for (int j = 0; j < std::max(1, options.jobs); ++j) workers.emplace_back(worker);
  for (std::thread& w : workers) w.join();

  return out;
}

// The report of the cases that ran: their rows, the convergence pair, the manifest.
ValidationReport assembleReport(const std::vector<std::string>& names,
                                const std::vector<std::optional<ValidationCaseResult>>& results,
                                const ValidationOptions& options, double transient) {
  ValidationReport report;
  std::map<std::string, const ValidationCaseResult*> byName;
  for (const auto& r : results) {
    if (r) report.cases.push_back(*r);
  }
  for (const ValidationCaseResult& c : report.cases) byName[c.name] = &c;
  if (std::find(names.begin(), names.end(), "convergence") != names.end()) {
    const std::vector<std::string> presets = convergencePresets(options);
    const auto coarse = byName.find("convergence-" + presets[0]);
    const auto fine = byName.find("convergence-" + presets[1]);
    if (coarse != byName.end() && fine != byName.end()) {
      report.convergence = ConvergenceSummary{presets[0],
                                              presets[1],
                                              coarse->second->stats.cdMean,
                                              fine->second->stats.cdMean,
                                              coarse->second->stats.clAmplitude,
                                              fine->second->stats.clAmplitude};
    }
  }
  nlohmann::json suite = {{"cases", names},
                          {"preset", options.preset},
                          {"duration", options.duration},
                          {"transient", transient},
                          {"jobs", options.jobs}};
  if (options.oscillationFrequency) suite["oscillationFrequency"] = *options.oscillationFrequency;
  if (options.maxCourant) suite["maxCourant"] = *options.maxCourant;
  if (options.ddtScheme) suite["ddtScheme"] = *options.ddtScheme;
  if (options.restartInterval) suite["restartInterval"] = *options.restartInterval;
  report.manifest = makeManifest(suite, std::nullopt, options.commandLine);

  return report;
}

}  // namespace

ValidationReport runValidation(const ValidationOptions& options) {
  const double transient = checkValidationOptions(options);
  const std::vector<std::string> names = validationCases(options);
  const std::vector<Job> jobs = validationJobs(names, options);
  fs::create_directories(options.outDir);
  const JobOutcomes outcomes = runJobs(jobs, options, transient);
  const ValidationReport report = assembleReport(names, outcomes.results, options, transient);
  const std::vector<std::string>& errors = outcomes.errors;
  std::string failed;
  for (const std::string& e : errors) {
    if (!e.empty()) failed += "\n  " + e;
  }
  if (report.cases.empty()) {  // keep the table of an earlier run rather than an empty one
    throw std::runtime_error("validate: every case failed; nothing written:" + failed);
  }

  writeValidationOutputs(report, options);
  if (!failed.empty()) {
    throw std::runtime_error(
        "validate: some cases failed (the table holds the others; run the same command again to "
        "resume):" +
        failed);
  }
  return report;
}

}  // namespace perceptfoam
