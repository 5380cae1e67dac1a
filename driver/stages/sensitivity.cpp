#include "driver/stages/sensitivity.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/sensitivity.h"
#include "learning/state_dict.h"

namespace perceptfoam {
namespace fs = std::filesystem;
using json = nlohmann::json;

SensitivityModel parseSensitivityModel(const std::string& argument) {
  const size_t eq = argument.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == argument.size())
    throw TrainingError("sensitivity: --model '" + argument +
                        "' must be LABEL=FILE or LABEL=random:SEED");
  SensitivityModel m;
  m.label = argument.substr(0, eq);
  const std::string what = argument.substr(eq + 1);
  if (what.rfind("random:", 0) == 0) {
    const std::optional<double> seed = parseDouble(what.substr(7));
    if (!seed || *seed < 0 || std::floor(*seed) != *seed)
      throw TrainingError("sensitivity: --model '" + argument +
                          "': the seed after random: must "
                          "be a whole number >= 0");
    m.randomSeed = static_cast<std::uint64_t>(*seed);
  } else {
    m.file = what;
  }
  return m;
}

SensitivityResult runSensitivity(const SensitivityOptions& o) {
  std::ostream& progress = o.progress ? *o.progress : std::cerr;
  if (o.models.empty()) throw TrainingError("sensitivity: give at least one --model");
  if (o.out.empty()) throw TrainingError("sensitivity: --out DIR is required");
  if (o.window < 1 || o.windows < 1)
    throw TrainingError("sensitivity: --window and --windows must be at least 1");

  // A random initialisation takes the architecture and the input standardisation of the first
  // file model (as the baseline agents do), or the defaults when there is none.
  learning::PerceptionConfig architecture;
  learning::Standardisation<float> standardisation =
      learning::Standardisation<float>::identity(architecture.taps);
  bool haveFile = false;
  for (const SensitivityModel& m : o.models) {
    if (m.file.empty()) continue;
    if (!fs::exists(m.file)) throw TrainingError("sensitivity: " + m.file + ": no such file");
    if (!haveFile) {
      learning::PerceptionNet<float> first = learning::load_perception_net<float>(m.file);
      architecture = first.config();
      standardisation = first.encoder.standardisation;
      haveFile = true;
    }
  }
  const Series series = loadSeries(o.data, architecture.taps);
  if (series.frames() < o.window)
    throw TrainingError(o.data + ": " + std::to_string(series.frames()) +
                        " samples, fewer than the window of " + std::to_string(o.window));
  const std::vector<int> starts = evenlySpaced(0, series.frames() - o.window, o.windows);

  SensitivityResult result;
  result.windowsUsed = static_cast<int>(starts.size());
  json models = json::array();
  for (const SensitivityModel& m : o.models) {
    Stopwatch clock;
    learning::PerceptionNet<float> net =
        m.file.empty() ? learning::PerceptionNet<float>(architecture, m.randomSeed)
                       : learning::load_perception_net<float>(m.file);
    if (m.file.empty()) net.encoder.standardisation = standardisation;
    const learning::Vec<float> s = learning::sensitivity_map(net, series.p, starts, o.window);
    result.labels.push_back(m.label);
    result.maps.emplace_back(s.data(), s.data() + s.size());
    models.push_back({{"label", m.label},
                      {"file", m.file},
                      {"random_seed", m.file.empty() ? json(m.randomSeed) : json(nullptr)},
                      {"sensitivity", result.maps.back()}});
    progress << "sensitivity: " << m.label << ": peak at tap "
             << std::distance(s.data(), std::max_element(s.data(), s.data() + s.size())) << " ("
             << formatDuration(clock.seconds()) << ")" << std::endl;
  }

  fs::create_directories(o.out);
  const int taps = architecture.taps;
  std::ostringstream csv;
  csv << "tap,theta_deg";
  for (const std::string& label : result.labels) csv << "," << label;
  csv << "\n";
  for (int i = 0; i < taps; ++i) {
    csv << i << "," << formatNumber(360.0 * i / taps);
    for (const auto& map : result.maps) csv << "," << formatNumber(map[size_t(i)]);
    csv << "\n";
  }
  writeFileAtomically((fs::path(o.out) / "sensitivity.csv").string(), csv.str());
  json manifest = makeManifest({{"data", o.data}, {"window", o.window}, {"windows", o.windows}},
                               std::nullopt, o.commandLine);
  writeJsonAtomically((fs::path(o.out) / "sensitivity.json").string(),
                      {{"data", o.data},
                       {"window", o.window},
                       {"windows_used", result.windowsUsed},
                       {"taps", taps},
                       {"models", models},
                       {"manifest", manifest}});
  if (o.plot) {
    const std::string failure = runPlotScript("plot_sensitivity.py", {o.out});
    if (!failure.empty()) progress << "sensitivity: no figure: " << failure << std::endl;
  }
  return result;
}

}  // namespace perceptfoam
