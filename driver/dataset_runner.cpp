#include "driver/dataset_runner.hpp"

#include <atomic>
#include <fstream>
#include <iostream>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "driver/case_writer.hpp"
#include "driver/dataset.hpp"
#include "driver/manifest.hpp"
#include "driver/sample_file.hpp"
#include "driver/simulate.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;

DataSetPlan dataSetPlan(const std::string& preset) {
  DataSetPlan plan;
  plan.preset = preset;
  if (preset == "reduced") {
    plan.trainLength = 1000;
    plan.testLength = 100;
  } else if (preset == "paper") {
    plan.trainLength = 5000;
    plan.testLength = 500;
  } else if (preset == "tiny") {  // CI: a few time units of each set
    plan.trainLength = 10;        // 100 samples: room for a few pretraining windows of 10
    plan.testLength = 5;
    plan.transient = 1;
    plan.pause = 1.5;  // test2 (seed 3) then holds twice, once whole between two moves
    // The kick (t 0-6) would outlast the 1-unit transient and move test4's "fixed" obstacle.
    plan.startupKick = false;
  } else {
    throw ConfigError("dataset: unknown --preset '" + preset + "' (allowed: reduced, paper, tiny)");
  }
  return plan;
}

std::vector<DataSetSpec> dataSetSpecs(const DataSetPlan& plan,
                                      const std::vector<std::string>& names) {
  auto spec = [&](const std::string& name, const std::string& mode, std::uint64_t seed,
                  double length) {
    nlohmann::json config = {{"preset", plan.mesh},
                             {"endTime", plan.transient + length},
                             {"writeInterval", std::min(10.0, plan.transient + length)},
                             {"obstacle", {{"mode", mode}, {"seed", seed}, {"pause", plan.pause}}},
                             {"startupKick", {{"enabled", plan.startupKick}}}};
    return DataSetSpec{name, parseCaseConfig(config, "dataset " + name), plan.transient};
  };
  const std::vector<DataSetSpec> all = {
      spec("train", "random", 1, plan.trainLength),
      spec("test1", "random", 2, plan.testLength),
      spec("test2", "intermittent", 3, plan.testLength),
      spec("test3", "sinusoid", 4, plan.testLength),
      spec("test4", "fixed", 5, plan.testLength),
  };
  std::vector<DataSetSpec> chosen;
  for (const std::string& name : names) {
    if (name == "all") return all;
    bool found = false;
    for (const DataSetSpec& s : all) {
      if (s.name == name) {
        chosen.push_back(s);
        found = true;
      }
    }
    if (!found) {
      throw ConfigError("dataset: unknown set '" + name +
                        "' (allowed: train, test1, test2, test3, test4, all)");
    }
  }
  return chosen;
}

namespace {

// Runs (or resumes) one set's case and writes its data file without the transient.
fs::path makeDataSet(const DataSetSpec& spec, const DataSetRunOptions& options) {
  const fs::path caseDir = options.outDir / spec.name;
  const nlohmann::json wanted = toJson(spec.config);
  if (fs::exists(caseDir / "perceptfoam.json")) {
    std::ifstream in(caseDir / "perceptfoam.json");
    // Re-read through the parser so that fields added to the config since the case was written
    // take their defaults: only a real difference in the case refuses the folder.
    const nlohmann::json existing = toJson(parseCaseConfig(
        nlohmann::json::parse(in).at("config"), (caseDir / "perceptfoam.json").string()));
    if (existing != wanted) {
      throw std::runtime_error(caseDir.string() +
                               " holds a case with another config; remove it or choose another "
                               "--out (existing: " +
                               existing.dump() + ")");
    }
  } else {
    writeCase(spec.config, caseDir, defaultCaseWriterOptions());
  }

  SimulateOptions simulate;
  simulate.label = spec.name;
  simulate.run.stallTimeout = options.stallTimeout;
  simulate.commandLine = options.commandLine;
  simulateCase(caseDir, simulate);

  MergedSamples merged = readMergedSamples((caseDir / "postProcessing" / "agentTaps").string());
  std::vector<Sample> kept;
  for (Sample& s : merged.samples) {
    if (s.time > spec.transient + 1e-9) kept.push_back(std::move(s));
  }
  std::ifstream in(caseDir / "perceptfoam.json");
  const nlohmann::json description = nlohmann::json::parse(in);
  nlohmann::json manifest = makeManifest(wanted, spec.config.obstacle.seed, options.commandLine);
  manifest["dataSet"] = {{"name", spec.name},
                         {"obstacleMode", spec.config.obstacle.mode},
                         {"transientDiscarded", spec.transient},
                         {"samples", kept.size()},
                         {"case", fs::absolute(caseDir).string()}};
  manifest["derived"] = description.at("derived");
  const fs::path dataFile = options.outDir / (spec.name + ".h5");
  writeDataSet(dataFile.string(), kept, manifest);
  writeJsonAtomically(dataFile.string() + ".manifest.json", manifest);
  std::cerr << "dataset: wrote " << dataFile.string() << " (" << kept.size() << " samples after "
            << spec.transient << " units of transient)" << std::endl;
  return dataFile;
}

}  // namespace

std::vector<fs::path> makeDataSets(const std::vector<DataSetSpec>& specs,
                                   const DataSetRunOptions& options) {
  fs::create_directories(options.outDir);
  std::vector<fs::path> files(specs.size());
  std::vector<std::string> errors(specs.size());
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    for (std::size_t i = next++; i < specs.size(); i = next++) {
      try {
        files[i] = makeDataSet(specs[i], options);
      } catch (const std::exception& e) {
        errors[i] = specs[i].name + ": " + e.what();
        std::cerr << "dataset: " << errors[i] << std::endl;
      }
    }
  };
  std::vector<std::thread> workers;
  for (int j = 0; j < std::max(1, options.jobs); ++j) workers.emplace_back(worker);
  for (std::thread& w : workers) w.join();
  std::string failed;
  for (const std::string& e : errors) {
    if (!e.empty()) failed += "\n  " + e;
  }
  if (!failed.empty()) {
    throw std::runtime_error("dataset: some sets failed (run the same command again to resume):" +
                             failed);
  }
  return files;
}

}  // namespace perceptfoam
