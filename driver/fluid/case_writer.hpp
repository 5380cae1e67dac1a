// Turns a CaseConfig into a runnable OpenFOAM case folder (`driver gen-case`).
//
// The case is a copy of the template cases/twoCylinder/ whose numbers all live in one file,
// system/caseParameters; the other dictionaries refer to them as $macros. So this writer only
// computes numbers (mesh resolution of the preset, time step, viscosity) and the motion command
// files, and a user can still read and edit the case with OpenFOAM's usual tools.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/fluid/case_config.hpp"

namespace perceptfoam {

// Resolution of one mesh preset. Every cell size of the small mesh is divided by `refinement`:
// cell counts scale with refinement^2 (docs/paper.md section 1, mesh presets).
struct MeshPreset {
  std::string name;
  double refinement;
  std::string purpose;
};
const std::vector<MeshPreset>& meshPresets();
const MeshPreset& meshPreset(const std::string& name);  // throws ConfigError for an unknown name

// Block counts and gradings of the background and disc meshes (the caseParameters entries).
struct MeshParameters {
  int nUpstream, nBoxX, nDownstream, nLateral, nBoxY;
  double gUpstream, gDownstream, gLateralIn, gLateralOut;
  int nAzimuthalQuarter, nRadial;
  double radialGrading;
  int nCellsX() const { return nUpstream + nBoxX + nDownstream; }
  int nCellsY() const { return 2 * nLateral + nBoxY; }
  long backgroundCells() const { return long(nCellsX()) * nCellsY(); }
  long discCells() const { return 4L * nAzimuthalQuarter * nRadial; }
  long totalCells(bool twoCylinders) const {
    return backgroundCells() + (twoCylinders ? 2 : 1) * discCells();
  }
};
MeshParameters meshParameters(const MeshPreset& preset);

// trackingInverseDistance's searchBoxDivisions: one voxel grid (n n 1) per mesh zone (background
// and each disc), over the zone's bounding box. The grid also decides the hole cutting (voxels
// touched by a wall mark the cells inside it), so it is what changes the solution. Rule:
// n = floor(sqrt(cells)), the grid inverseDistance derives for itself (inverseDistance-
// CellCellStencil.C), so that both methods cut the same holes and give identical samples. A
// decomposed run counts one processor's cells (each processor voxelises its own part).
std::string searchBoxDivisions(long cellsPerProcessor, int zones);

// The time step: the configured one, or sampleInterval / k with the smallest k that keeps the
// estimated maximum Courant number below maxCourant. The estimate scales the small mesh's
// measured Courant number (0.5 at dt 0.02 with the agent moving at the paper's top speed
// (docs/paper.md section 6)) with the refinement.
double resolveDeltaT(const CaseConfig& config);

// The obstacle's and the agent's commands for [0, endTime], as the case files hold them.
std::vector<MoveCommand> obstacleCommands(const CaseConfig& config);

// The obstacle's in-line (x) commands when config.obstacle.inlineAmplitude > 0 (empty otherwise),
// for commands/obstacleInline.txt: a half-cosine ramp 0 -> +A over [0, T/4], then half-cosine
// moves of T/2 alternating between -A and +A up to endTime, which is exactly x = A sin(2 pi t / T)
// for t >= T/4 (T = 1 / inlineFrequency). The case's obstacleZone then combines its y and x
// commandedMotion functions with OpenFOAM's multiMotion.
std::vector<MoveCommand> inlineOscillationCommands(const CaseConfig& config);

struct CaseWriterOptions {
  std::filesystem::path templateDir;  // default: <source>/cases/twoCylinder
  std::filesystem::path pluginDir;    // folder holding libperceptFoam.so
  bool overwrite = false;             // replace an existing case folder
};
CaseWriterOptions defaultCaseWriterOptions();

// Writes the case folder `outDir` (created; an existing non-empty folder is an error unless
// options.overwrite). Also writes outDir/perceptfoam.json: the resolved config and the derived
// numbers (cells, deltaT), so every run can say what it ran. Returns that JSON.
nlohmann::json writeCase(const CaseConfig& config, const std::filesystem::path& outDir,
                         const CaseWriterOptions& options);

// Lets a written case run on to `endTime` (later than its own): a wake that has not settled by the
// end of a long run is run longer instead of again. The obstacle's command files get the commands
// the longer config implies, which must move the body exactly as the old ones did up to the old
// endTime (the solver replays them on a restart); system/caseParameters and perceptfoam.json get
// the new endTime, and perceptfoam.json's "extensions" records the change. Time folders and
// samples stay, so `simulate` resumes from the last written time. Only while no solver runs the
// case (the caller holds its run lock). Throws ConfigError for an endTime not after the case's,
// outside the config's range or not a multiple of its writeInterval, and std::runtime_error for a
// motion that would change.
void extendCase(const std::filesystem::path& caseDir, double endTime);

// The config a case folder was written with (its perceptfoam.json), read through the parser, so
// that fields added to the config since then take their defaults: comparing it with a wanted
// config refuses a folder only for a real difference. Throws naming the file.
CaseConfig readCaseConfig(const std::filesystem::path& caseDir);

}  // namespace perceptfoam
