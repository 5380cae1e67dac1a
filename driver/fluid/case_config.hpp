// The case configuration: one JSON file that says everything `driver gen-case` needs.
//
// Every field is optional and has a documented default; caseConfigSchema() is the single source of
// truth for names, types, ranges and meanings (the parser, toJson, `driver gen-case --help-config`
// and docs/config.md all come from it), so the documentation cannot drift from what is accepted.
//
// Bad input never passes silently. Messages always name the file, the field and what is allowed:
//   cfg.json: unknown field 'obstcle' (allowed: preset, geometry, Re, ...)
//   cfg.json: field 'Re' must be a number
//   cfg.json: field 'obstacle.speedRange[0]' = 0 is out of range (0, 2]
// All of them are thrown as ConfigError (a std::runtime_error).
//
// Example (every field at its default except two):
//   { "Re": 150, "obstacle": { "mode": "random", "seed": 7 } }
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "driver/core/config_schema.hpp"
#include "driver/core/move_command.hpp"

namespace perceptfoam {

// Up-and-back bump of the obstacle at the start of a fixed-obstacle run, which breaks the symmetry
// of the flow so that vortex shedding starts within tens of time units instead of ~100.
struct StartupKickConfig {
  bool enabled = true;
  double start = 0.0;      // time the bump starts
  double amplitude = 0.3;  // peak displacement in D (towards +y, or -y if +y would leave [-1, 1])
  double duration = 6.0;   // time for the whole bump: two half-cosine moves of duration/2 each
};

// How the obstacle (upstream cylinder) moves; see trajectory.hpp for the generators.
struct ObstacleConfig {
  std::string mode = "fixed";                  // fixed | random | intermittent | sinusoid
  std::uint64_t seed = 1;                      // seed of the random and intermittent trajectories
  double y = 0.0;                              // position in fixed mode
  std::array<double, 2> speedRange{0.2, 0.4};  // mean speed of one move, drawn uniformly
  std::array<double, 2> yRange{-1.0, 1.0};     // targets of the moves, drawn uniformly
  double minMoveTime = 1.0;                    // shortest duration of one move
  double pause = 5.0;                          // intermittent: hold after each move
  double sinusoidMean = 0.5;                   // sinusoid: y = mean +- amplitude
  double sinusoidAmplitude = 0.5;
  double sinusoidPeriod = 20.0;
  // In-line (x, along the stream) oscillation on top of the y motion, for the validation case of
  // docs/paper.md section 8: x = inlineAmplitude sin(2 pi inlineFrequency t); 0 = none.
  double inlineAmplitude = 0.0;
  double inlineFrequency = 0.3;
};

// The agent (downstream, tapped cylinder).
struct AgentConfig {
  double y0 = 0.0;                    // position before the first command
  std::vector<MoveCommand> commands;  // pre-scripted moves (validated like the command file)
  bool waitForCommands = false;       // solver waits for the driver's next command (coupling)
  double commandTimeout = 600.0;      // wall seconds the solver waits before failing
};

// PIMPLE settings passed to fvSolution.
struct SolverConfig {
  int nCorrectors = 2;
  int nOuterCorrectors = 1;
  double pTolerance = 1e-6;
  // Time scheme of fvSchemes' ddtSchemes. Euler (first order) is what every data set and policy
  // was made with; backward (second order) closes the oscillating validation case's time error.
  std::string ddtScheme = "Euler";
  // How the overset stencil finds donor cells (fvSchemes' oversetInterpolation method).
  // trackingInverseDistance searches a voxel grid per mesh zone, walking from a seed cell, where
  // inverseDistance rebuilds octrees over every cell each step (~40% of a small run's time); both
  // give the same donors (tests/solver/overset_method_test.cpp).
  std::string oversetMethod = "trackingInverseDistance";
};

struct CaseConfig {
  std::string preset = "small";          // small | medium | paperCoarse | paperFine
  std::string geometry = "twoCylinder";  // twoCylinder | singleCylinder
  double Re = 100.0;                     // U D / nu
  double spacing = 6.0;                  // agent centre x - obstacle centre x, in D
  double maxCourant = 0.5;               // bound on the time step
  std::optional<double> deltaT;          // fixed time step; nullopt = derived from the preset
  double sampleInterval = 0.1;           // pressure-tap sampling interval
  double endTime = 20.0;                 // simulated time units
  double writeInterval = 5.0;            // OpenFOAM write (restart) interval
  int nTaps = 200;                       // pressure taps round the agent
  StartupKickConfig startupKick;
  ObstacleConfig obstacle;
  AgentConfig agent;
  SolverConfig solver;
};

// The field table: parsing, toJson and the documentation come from it.
const ConfigSchema<CaseConfig>& caseConfigSchema();

// Reads and validates a JSON file (comments allowed). Throws ConfigError naming `path`.
CaseConfig loadCaseConfig(const std::string& path);

// Validates an already parsed JSON value; `sourceName` (usually the file name) starts every error.
CaseConfig parseCaseConfig(const nlohmann::json& json, const std::string& sourceName);

// The fully resolved configuration, every field present (deltaT null when not given). Feeding it
// back to parseCaseConfig gives the same CaseConfig.
nlohmann::json toJson(const CaseConfig& config);

}  // namespace perceptfoam
