#include "driver/fluid/case_writer.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "driver/core/command_file.hpp"
#include "driver/core/file_util.hpp"
#include "driver/core/manifest.hpp"
#include "driver/core/numbers.hpp"
#include "driver/core/run_lock.hpp"
#include "driver/fluid/trajectory.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;

const std::vector<MeshPreset>& meshPresets() {
  // Cells: small 9,792; the paper's meshes had 67,352 (coarse) and 89,400 (fine) cells.
  static const std::vector<MeshPreset> presets = {
      {"small", 1.0, "CI, demos and the reduced reproduction (~4-6.5 wall-s per time unit)"},
      {"medium", 1.8, "single-cylinder validation within ~3% of the literature"},
      {"paperCoarse", 2.62, "close to the paper's coarse mesh (67,352 cells)"},
      {"paperFine", 3.02, "close to the paper's fine mesh (89,400 cells)"},
  };
  return presets;
}

const MeshPreset& meshPreset(const std::string& name) {
  for (const MeshPreset& preset : meshPresets()) {
    if (preset.name == name) return preset;
  }
  throw ConfigError("unknown mesh preset '" + name +
                    "' (allowed: small, medium, paperCoarse, paperFine)");
}

MeshParameters meshParameters(const MeshPreset& preset) {
  const double f = preset.refinement;
  auto count = [f](double cellsAtSmall) { return std::max(1, int(std::lround(cellsAtSmall * f))); };
  MeshParameters mesh{};
  // Background: uniform box spacing 0.33/f, far-field cells 2.2/f (inlet, sides) and 2.0/f
  // (outlet); the expansion ratios (last/first cell of a segment) do not depend on f.
  mesh.nUpstream = count(14);
  mesh.nBoxX = count(20.0 / 0.33);
  mesh.nDownstream = count(30);
  mesh.nLateral = count(14);
  mesh.nBoxY = count(12.0 / 0.33);
  mesh.gUpstream = 0.33 / 2.2;
  mesh.gDownstream = 2.0 / 0.33;
  mesh.gLateralIn = 0.33 / 2.2;
  mesh.gLateralOut = 2.2 / 0.33;
  // Discs: 64 azimuthal x 24 radial cells at f = 1, first wall cell 0.037 D.
  mesh.nAzimuthalQuarter = count(16);
  mesh.nRadial = count(24);
  mesh.radialGrading = 10;
  return mesh;
}

std::string searchBoxDivisions(long cellsPerProcessor, int zones) {
  const long n = std::max(1L, long(std::floor(std::sqrt(double(cellsPerProcessor)))));
  const std::string grid = "(" + std::to_string(n) + " " + std::to_string(n) + " 1)";
  std::string list = "(";
  for (int zone = 0; zone < zones; ++zone) list += (zone ? " " : "") + grid;
  return list + ")";
}

double resolveDeltaT(const CaseConfig& config) {
  if (config.deltaT) return *config.deltaT;
  // Measured on the small mesh: max Courant ~0.5 at dt = 0.02 (0.1/5). Co ~ dt / h and h ~ 1/f.
  const double refinement = meshPreset(config.preset).refinement;
  const double stepsPerSample = config.sampleInterval / 0.02 * refinement * 0.5 / config.maxCourant;
  const int k = std::max(1, int(std::ceil(stepsPerSample - 1e-9)));
  return config.sampleInterval / k;
}

std::vector<MoveCommand> obstacleCommands(const CaseConfig& config) {
  return obstacleCommandsForCase(config, 0.0, config.endTime, 0.0, config.sampleInterval);
}

std::vector<MoveCommand> inlineOscillationCommands(const CaseConfig& config) {
  const ObstacleConfig& o = config.obstacle;
  std::vector<MoveCommand> commands;
  if (o.inlineAmplitude <= 0) return commands;
  const double period = 1.0 / o.inlineFrequency;
  commands.push_back({0.0, period / 4, o.inlineAmplitude});
  for (long k = 0; commands.back().tEnd < config.endTime; ++k) {
    // each move starts exactly where the previous one ended (no round-off overlap)
    const double end = period / 4 + double(k + 1) * period / 2;
    commands.push_back(
        {commands.back().tEnd, end, k % 2 == 0 ? -o.inlineAmplitude : o.inlineAmplitude});
  }
  return commands;
}

CaseWriterOptions defaultCaseWriterOptions() {
  CaseWriterOptions options;
  options.templateDir = fs::path(PERCEPTFOAM_SOURCE_DIR) / "cases" / "twoCylinder";
  const char* libDir = std::getenv("PERCEPTFOAM_LIB_DIR");
  options.pluginDir = libDir ? fs::path(libDir) : fs::path(PERCEPTFOAM_PLUGIN_DIR);
  return options;
}

namespace {

std::string readText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

void writeText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

// Sets `key value;` in an OpenFOAM dictionary text, keeping the line's comment. The template
// must already have the key: a missing one means template and writer disagree.
void setEntry(std::string& dict, const std::string& key, const std::string& value,
              const fs::path& file) {
  const std::regex entry("(^|\n)(" + key + ")([ \t]+)[^;\n]*;");
  std::smatch match;
  if (!std::regex_search(dict, match, entry)) {
    throw std::runtime_error(file.string() + ": template has no entry '" + key + "'");
  }
  const std::string padding = match[3].str();
  dict.replace(match.position(0), match.length(0), match[1].str() + key + padding + value + ";");
}

// Replaces the entries of a one-line sub-dictionary `name { ... }` of the template.
void setOneLineBlock(std::string& dict, const std::string& name, const std::string& entries,
                     const fs::path& file) {
  const std::regex block("(^|\n)(" + name + ")([ \t]+)\\{[^\n]*\\}");
  std::smatch match;
  if (!std::regex_search(dict, match, block)) {
    throw std::runtime_error(file.string() + ": template has no one-line block '" + name + "'");
  }
  dict.replace(match.position(0), match.length(0),
               match[1].str() + name + match[3].str() + "{ " + entries + " }");
}

// The overset stencil's dictionary: inverseDistance reads a searchBoxDivisions of its own (one
// vector, for a different purpose), so the tracking grids are written for the tracking method only.
std::string oversetSearchEntries(const CaseConfig& config, const MeshParameters& mesh,
                                 bool twoCylinders) {
  std::string entries = "method " + config.solver.oversetMethod + ";";
  if (config.solver.oversetMethod == "trackingInverseDistance") {
    entries += " searchBoxDivisions " +
               searchBoxDivisions(mesh.totalCells(twoCylinders), twoCylinders ? 3 : 2) + ";";
  }
  return entries;
}

// Replaces the sub-dictionary `name { ... }` (indented as in the template) with `replacement`.
void replaceBlock(std::string& dict, const std::string& name, const std::string& replacement,
                  const fs::path& file) {
  const std::string open = "\n    " + name + "\n    {";
  const std::size_t begin = dict.find(open);
  const std::size_t end = dict.find("\n    }", begin == std::string::npos ? 0 : begin);
  if (begin == std::string::npos || end == std::string::npos) {
    throw std::runtime_error(file.string() + ": template has no block '" + name + "'");
  }
  dict.replace(begin, end + 6 - begin, replacement);
}

// The obstacle zone moving in y (its commands/obstacle.txt) and in x (commands/obstacleInline.txt),
// the two displacements added by OpenFOAM's multiMotion.
const char* const kInlineObstacleZone = R"(
    obstacleZone
    {
        solidBodyMotionFunction multiMotion;
        multiMotionCoeffs
        {
            // Across the stream: the obstacle's trajectory (start-up kick, holds).
            crossStream
            {
                solidBodyMotionFunction commandedMotion;
                commandFile     "<case>/commands/obstacle.txt";
                axis            (0 1 0);
                y0              $obstacleY0;
                waitForCommands false;
            }
            // Along the stream: the in-line oscillation (obstacle.inlineAmplitude, written by
            // driver gen-case); "y" of these commands is the x displacement.
            inLine
            {
                solidBodyMotionFunction commandedMotion;
                commandFile     "<case>/commands/obstacleInline.txt";
                axis            (1 0 0);
                y0              0;
                waitForCommands false;
            }
        }
    })";

void removeLinesContaining(std::string& text, const std::string& needle) {
  std::istringstream in(text);
  std::string line, kept;
  while (std::getline(in, line)) {
    if (line.find(needle) == std::string::npos) kept += line + "\n";
  }
  text = kept;
}

std::string flag(bool value) { return value ? "true" : "false"; }

}  // namespace

nlohmann::json writeCase(const CaseConfig& config, const fs::path& outDir,
                         const CaseWriterOptions& options) {
  // The folder's run lock (run_lock.hpp) is not part of the case: a folder holding only the lock
  // (and records of takers) counts as empty, and a replaced case keeps it.
  bool hasContent = false;
  if (fs::is_directory(outDir))
    for (const fs::directory_entry& entry : fs::directory_iterator(outDir))
      hasContent = hasContent || !RunLock::isLockFile(entry.path().filename().string());
  else
    hasContent = fs::exists(outDir);
  if (hasContent) {
    if (!options.overwrite) {
      throw std::runtime_error(outDir.string() +
                               " exists and is not empty (pass --force to replace it)");
    }
    if (fs::is_directory(outDir))
      removeFolderContents(outDir.string());
    else
      fs::remove_all(outDir);
  }
  if (!fs::is_directory(options.templateDir / "system")) {
    throw std::runtime_error("case template not found: " + options.templateDir.string());
  }
  if (!fs::exists(options.pluginDir / "libperceptFoam.so")) {
    throw std::runtime_error(
        "OpenFOAM plugin not found: " + (options.pluginDir / "libperceptFoam.so").string() +
        " (build the project, or set PERCEPTFOAM_LIB_DIR)");
  }
  fs::create_directories(outDir);
  for (const char* entry : {"0.orig", "constant", "system", "Allrun", "Allclean", "case.foam"}) {
    fs::copy(options.templateDir / entry, outDir / entry, fs::copy_options::recursive);
  }
  fs::remove_all(outDir / "constant" / "polyMesh");
  fs::create_directories(outDir / "commands");

  const bool twoCylinders = config.geometry == "twoCylinder";
  const MeshParameters mesh = meshParameters(meshPreset(config.preset));
  const double deltaT = resolveDeltaT(config);

  // system/caseParameters: every number the dictionaries use.
  const fs::path parametersFile = outDir / "system" / "caseParameters";
  std::string parameters = readText(parametersFile);
  auto set = [&](const std::string& key, const std::string& value) {
    setEntry(parameters, key, value, parametersFile);
  };
  auto setNumber = [&](const std::string& key, double value) { set(key, formatNumber(value)); };
  set("caseGeometry", config.geometry);
  set("preset", config.preset);
  setNumber("nu", 1.0 / config.Re);  // U = D = 1
  setNumber("agentX", config.spacing);
  set("tapPatch", twoCylinders ? "agent" : "obstacle");
  set("otherPatch", twoCylinders ? "obstacle" : "none");
  setNumber("deltaT", deltaT);
  setNumber("endTime", config.endTime);
  setNumber("writeInterval", config.writeInterval);
  setNumber("sampleInterval", config.sampleInterval);
  setNumber("nTaps", config.nTaps);
  setNumber("nCorrectors", config.solver.nCorrectors);
  setNumber("nOuterCorrectors", config.solver.nOuterCorrectors);
  setNumber("pTolerance", config.solver.pTolerance);
  set("ddtScheme", config.solver.ddtScheme);
  setOneLineBlock(parameters, "oversetSearch", oversetSearchEntries(config, mesh, twoCylinders),
                  parametersFile);
  setNumber("obstacleY0", 0.0);
  setNumber("agentY0", config.agent.y0);
  set("agentWaitForCommands", flag(config.agent.waitForCommands));
  setNumber("commandTimeout", config.agent.commandTimeout);
  setNumber("nUpstream", mesh.nUpstream);
  setNumber("gUpstream", mesh.gUpstream);
  setNumber("nBoxX", mesh.nBoxX);
  setNumber("nDownstream", mesh.nDownstream);
  setNumber("gDownstream", mesh.gDownstream);
  setNumber("nLateral", mesh.nLateral);
  setNumber("gLateralIn", mesh.gLateralIn);
  setNumber("gLateralOut", mesh.gLateralOut);
  setNumber("nBoxY", mesh.nBoxY);
  setNumber("nCellsX", mesh.nCellsX());
  setNumber("nCellsY", mesh.nCellsY());
  setNumber("nAzimuthalQuarter", mesh.nAzimuthalQuarter);
  setNumber("nRadial", mesh.nRadial);
  setNumber("radialGrading", mesh.radialGrading);
  writeText(parametersFile, parameters);

  if (config.obstacle.inlineAmplitude > 0) {
    const fs::path dynamicMeshDict = outDir / "constant" / "dynamicMeshDict";
    std::string dict = readText(dynamicMeshDict);
    replaceBlock(dict, "obstacleZone", kInlineObstacleZone, dynamicMeshDict);
    writeText(dynamicMeshDict, dict);
    CommandFileWriter((outDir / "commands" / "obstacleInline.txt").string())
        .append(inlineOscillationCommands(config));
  }
  if (!twoCylinders) {
    const fs::path dynamicMeshDict = outDir / "constant" / "dynamicMeshDict";
    std::string dict = readText(dynamicMeshDict);
    replaceBlock(dict, "agentZone", "", dynamicMeshDict);
    writeText(dynamicMeshDict, dict);
    const fs::path setFieldsDict = outDir / "system" / "setFieldsDict";
    std::string fields = readText(setFieldsDict);
    removeLinesContaining(fields, "agentZone");
    writeText(setFieldsDict, fields);
  }

  // Motion: the obstacle's whole trajectory now; the agent's scripted moves (a coupled run's
  // driver appends more while the solver runs).
  CommandFileWriter((outDir / "commands" / "obstacle.txt").string())
      .append(obstacleCommands(config));
  // A coupled case starts with no agent commands: `driver simulate --live` (or a learner)
  // sends them one move at a time while the solver waits.
  CommandFileWriter agentCommands((outDir / "commands" / "agent.txt").string());
  if (!config.agent.waitForCommands) agentCommands.append(config.agent.commands);

  writeText(outDir / "caseEnvironment",
            "# Runtime environment of this case (sourced by Allrun), written by driver gen-case.\n"
            "# Debian's /usr/share/openfoam/etc/bashrc is broken; the solvers need only\n"
            "# WM_PROJECT_DIR, and the plugin must be on the library path.\n"
            "export WM_PROJECT_DIR=/usr/share/openfoam\n"
            ": \"${PERCEPTFOAM_LIB_DIR:=" +
                fs::absolute(options.pluginDir).lexically_normal().string() +
                "}\"\n"
                "export LD_LIBRARY_PATH=\"$PERCEPTFOAM_LIB_DIR:/usr/lib/openmpi-system"
                "${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}\"\n");

  nlohmann::json description;
  description["config"] = toJson(config);
  description["derived"] = {{"deltaT", deltaT},
                            {"stepsPerSample", std::lround(config.sampleInterval / deltaT)},
                            {"cells", mesh.totalCells(twoCylinders)},
                            {"refinement", meshPreset(config.preset).refinement},
                            {"nu", 1.0 / config.Re}};
  description["manifest"] = makeManifest(description["config"], config.obstacle.seed, {});
  writeJsonAtomically(outDir / "perceptfoam.json", description);
  return description;
}

namespace {

// Largest difference between two trajectories' positions over [0, until], on a grid fine enough
// for half-cosine moves of a tenth of a unit, plus every command's start and end.
double largestPositionDifference(const std::vector<MoveCommand>& a,
                                 const std::vector<MoveCommand>& b, double until) {
  const HalfCosineTrajectory first(a, 0.0), second(b, 0.0);
  std::vector<double> times;
  for (double t = 0; t <= until; t += 0.005) times.push_back(t);
  for (const std::vector<MoveCommand>* commands : {&a, &b})
    for (const MoveCommand& c : *commands)
      for (double t : {c.tStart, c.tEnd})
        if (t <= until) times.push_back(t);
  double largest = 0;
  for (double t : times)
    largest = std::max(largest, std::fabs(first.position(t) - second.position(t)));
  return largest;
}

}  // namespace

void extendCase(const fs::path& caseDir, double endTime) {
  const fs::path descriptionFile = caseDir / "perceptfoam.json";
  nlohmann::json description = readJsonFile(descriptionFile.string());
  const CaseConfig config = parseCaseConfig(description.at("config"), descriptionFile.string());
  if (!(endTime > config.endTime + 1e-9)) {
    throw ConfigError(descriptionFile.string() + ": new endTime " + formatNumber(endTime) +
                      " must be after the case's endTime " + formatNumber(config.endTime));
  }
  // The longer config goes through the parser, so that its field table checks the new end too.
  nlohmann::json extendedConfig = description.at("config");
  extendedConfig["endTime"] = endTime;
  const CaseConfig extended = parseCaseConfig(extendedConfig, descriptionFile.string());
  // Restarts write every writeInterval from a written time, so only then is the new end written.
  const double writes = endTime / config.writeInterval;
  if (std::fabs(writes - std::round(writes)) > 1e-9 * writes) {
    throw ConfigError(descriptionFile.string() + ": new endTime " + formatNumber(endTime) +
                      " is not a multiple of the case's writeInterval " +
                      formatNumber(config.writeInterval) +
                      " (the run must end on a restart time); nearest: " +
                      formatNumber(std::ceil(writes) * config.writeInterval));
  }

  // The commands first: were the extension cut short, running it again redoes it.
  std::vector<std::pair<fs::path, std::vector<MoveCommand>>> files = {
      {caseDir / "commands" / "obstacle.txt", obstacleCommands(extended)}};
  if (config.obstacle.inlineAmplitude > 0)
    files.push_back(
        {caseDir / "commands" / "obstacleInline.txt", inlineOscillationCommands(extended)});
  for (const auto& [path, commands] : files) {
    const std::vector<MoveCommand> existing = parseCommandFile(path.string());
    const double difference = largestPositionDifference(existing, commands, config.endTime);
    if (difference > 1e-9) {
      throw std::runtime_error(
          path.string() + ": the commands of endTime " + formatNumber(endTime) +
          " move the obstacle differently before t = " + formatNumber(config.endTime) +
          " (by up to " + formatNumber(difference) +
          " D), so the case cannot be extended; run a new case instead");
    }
  }
  for (const auto& [path, commands] : files) {
    const fs::path temporary = path.string() + ".extending";
    fs::remove(temporary);
    CommandFileWriter(temporary.string()).append(commands);
    fs::rename(temporary, path);
  }

  const fs::path parametersFile = caseDir / "system" / "caseParameters";
  std::string parameters = readText(parametersFile);
  setEntry(parameters, "endTime", formatNumber(endTime), parametersFile);
  writeFileAtomically(parametersFile.string(), parameters);

  description["config"] = toJson(extended);
  description["extensions"].push_back(
      {{"fromEndTime", config.endTime},
       {"toEndTime", endTime},
       {"manifest", makeManifest(description["config"], config.obstacle.seed, {})}});
  writeJsonAtomically(descriptionFile.string(), description);
}

CaseConfig readCaseConfig(const fs::path& caseDir) {
  const fs::path descriptionFile = caseDir / "perceptfoam.json";
  return parseCaseConfig(readJsonFile(descriptionFile.string()).at("config"),
                         descriptionFile.string());
}

}  // namespace perceptfoam
