#include "driver/fluid/case_config.hpp"

#include <cmath>
#include <limits>

#include "driver/core/numbers.hpp"

namespace perceptfoam {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();

// `agent.commands`: [[tStart, tEnd, yTarget], ...], each move valid after the one before.
void readCommands(CaseConfig& c, const json& value, const ConfigSource& source) {
  const std::string name = "agent.commands";
  if (!value.is_array())
    source.fail("field '" + name + "' must be an array of [tStart, tEnd, yTarget]");
  std::vector<MoveCommand>& out = c.agent.commands;
  out.clear();
  for (size_t i = 0; i < value.size(); ++i) {
    const json& item = value[i];
    const std::string itemName = name + "[" + std::to_string(i) + "]";
    if (!item.is_array() || item.size() != 3 || !item[0].is_number() || !item[1].is_number() ||
        !item[2].is_number()) {
      source.fail("field '" + itemName +
                  "' must be an array of three numbers [tStart, tEnd, yTarget]");
    }
    MoveCommand command{item[0].get<double>(), item[1].get<double>(), item[2].get<double>()};
    const std::string problem =
        moveCommandProblem(command, out.empty() ? nullptr : &out.back(), -1.0, 1.0);
    if (!problem.empty()) source.fail("field '" + itemName + "' = " + item.dump() + ": " + problem);
    out.push_back(command);
  }
}

json writeCommands(const CaseConfig& c) {
  json commands = json::array();
  for (const MoveCommand& m : c.agent.commands) commands.push_back({m.tStart, m.tEnd, m.yTarget});
  return commands;
}

void checkCrossFields(const CaseConfig& c, const ConfigSource& reader) {
  if (c.deltaT) {
    double dt = *c.deltaT;
    double steps = c.sampleInterval / dt;
    double n = std::round(steps);
    if (n < 1 || std::fabs(n * dt - c.sampleInterval) > 1e-9 * c.sampleInterval) {
      std::string nearest;
      if (steps < 1) {
        nearest = formatNumber(c.sampleInterval) + " (sampleInterval/1)";
      } else {
        double below = std::floor(steps), above = std::ceil(steps);
        nearest = formatNumber(c.sampleInterval / below) + " (sampleInterval/" +
                  formatNumber(below) + "), " + formatNumber(c.sampleInterval / above) +
                  " (sampleInterval/" + formatNumber(above) + ")";
      }
      reader.fail(
          "field 'deltaT' = " + formatNumber(dt) +
          " does not divide sampleInterval = " + formatNumber(c.sampleInterval) +
          " (to 1e-9 relative; samples must fall on time steps); nearest valid values: " + nearest);
    }
  }
  double writes = c.writeInterval / c.sampleInterval;
  double m = std::round(writes);
  if (m < 1 || std::fabs(writes - m) > 1e-9 * writes) {
    double below = std::max(1.0, std::floor(writes)), above = std::max(1.0, std::ceil(writes));
    std::string nearest = formatNumber(gridTime((long long)below, c.sampleInterval));
    if (above != below)
      nearest += ", " + formatNumber(gridTime((long long)above, c.sampleInterval));
    reader.fail("field 'writeInterval' = " + formatNumber(c.writeInterval) +
                " is not a multiple of sampleInterval = " + formatNumber(c.sampleInterval) +
                " (restarts must fall on sample times); nearest valid values: " + nearest);
  }
  const ObstacleConfig& o = c.obstacle;
  if (o.speedRange[0] > o.speedRange[1]) {
    reader.fail("field 'obstacle.speedRange' = [" + formatNumber(o.speedRange[0]) + ", " +
                formatNumber(o.speedRange[1]) + "] must have lo <= hi");
  }
  if (o.inlineAmplitude > 0 && 2 * M_PI * o.inlineAmplitude * o.inlineFrequency > 1.0) {
    reader.fail("fields 'obstacle.inlineAmplitude' = " + formatNumber(o.inlineAmplitude) +
                " and 'obstacle.inlineFrequency' = " + formatNumber(o.inlineFrequency) +
                " give a peak in-line speed 2 pi A f = " +
                formatNumber(2 * M_PI * o.inlineAmplitude * o.inlineFrequency) +
                " > 1 U (the time step is sized for body speeds up to ~0.6 U)");
  }
  if (!(o.yRange[0] < o.yRange[1])) {
    reader.fail("field 'obstacle.yRange' = [" + formatNumber(o.yRange[0]) + ", " +
                formatNumber(o.yRange[1]) + "] must have lo < hi");
  }
  double low = o.sinusoidMean - o.sinusoidAmplitude, high = o.sinusoidMean + o.sinusoidAmplitude;
  if (low < -1 - 1e-12 || high > 1 + 1e-12) {
    reader.fail("fields 'obstacle.sinusoidMean' = " + formatNumber(o.sinusoidMean) +
                " and 'obstacle.sinusoidAmplitude' = " + formatNumber(o.sinusoidAmplitude) +
                " move the obstacle over [" + formatNumber(low) + ", " + formatNumber(high) +
                "], which leaves [-1, 1] (mean +- amplitude must stay within [-1, 1])");
  }
  if (c.geometry == "singleCylinder" && o.mode != "fixed") {
    reader.fail("field 'obstacle.mode' = \"" + o.mode +
                "\" needs geometry \"twoCylinder\" (a single-cylinder case has no obstacle to "
                "move; allowed with singleCylinder: fixed)");
  }
}

ConfigSchema<CaseConfig> makeSchema() {
  ConfigSchema<CaseConfig> s("configuration");
  s.choice(
       "preset", {"small", "medium", "paperCoarse", "paperFine"},
       "mesh preset: small (~10k cells, CI and demos) up to the paper's fine mesh",
       [](auto& c) -> auto& { return c.preset; })
      .choice(
          "geometry", {"twoCylinder", "singleCylinder"},
          "twoCylinder (obstacle + agent) or singleCylinder (validation; the one cylinder is "
          "tapped)",
          [](auto& c) -> auto& { return c.geometry; })
      .number(
          "Re", {10, 300}, "Reynolds number U D / nu (U = D = 1)",
          [](auto& c) -> auto& { return c.Re; })
      .number(
          "spacing", {5, 10}, "agent centre x minus obstacle centre x, in D",
          [](auto& c) -> auto& { return c.spacing; })
      .number(
          "maxCourant", {0, 1, true, false}, "largest Courant number the time step may reach",
          [](auto& c) -> auto& { return c.maxCourant; })
      .optionalNumber(
          "deltaT", {0, kInf, true, false},
          "fixed time step; null = derived from the preset and maxCourant",
          [](auto& c) -> auto& { return c.deltaT; }, "must divide sampleInterval")
      .number(
          "sampleInterval", {0.01, 10}, "pressure-tap sampling interval (0.1 = the paper's 10 Hz)",
          [](auto& c) -> auto& { return c.sampleInterval; })
      .number(
          "endTime", {0, 1e6, true, false}, "simulated time units to run",
          [](auto& c) -> auto& { return c.endTime; })
      .number(
          "writeInterval", {0, 1e6, true, false},
          "interval of OpenFOAM's field writes (restart points)",
          [](auto& c) -> auto& { return c.writeInterval; }, "multiple of sampleInterval")
      .integer(
          "nTaps", {8, 2000}, "pressure taps round the agent cylinder",
          [](auto& c) -> auto& { return c.nTaps; });

  s.object("startupKick", "up-and-back bump of a fixed obstacle that starts vortex shedding early")
      .boolean(
          "startupKick.enabled", "apply the bump (only when obstacle.mode is fixed)",
          [](auto& c) -> auto& { return c.startupKick.enabled; })
      .number(
          "startupKick.start", {0, kInf}, "time the bump starts",
          [](auto& c) -> auto& { return c.startupKick.start; })
      .number(
          "startupKick.amplitude", {0, 1},
          "peak displacement in D (towards +y, or -y where +y would leave [-1, 1])",
          [](auto& c) -> auto& { return c.startupKick.amplitude; })
      .number(
          "startupKick.duration", {0, 100, true, false},
          "time for the whole bump (two half-cosine moves of duration/2)",
          [](auto& c) -> auto& { return c.startupKick.duration; });

  s.object("obstacle", "motion of the upstream cylinder")
      .choice(
          "obstacle.mode", {"fixed", "random", "intermittent", "sinusoid"},
          "fixed at y; random chain of moves; intermittent = random with a pause after each "
          "move; one-sided sinusoid",
          [](auto& c) -> auto& { return c.obstacle.mode; })
      .seed(
          "obstacle.seed", "seed of the random and intermittent trajectories",
          [](auto& c) -> auto& { return c.obstacle.seed; })
      .number(
          "obstacle.y", {-1, 1}, "position in fixed mode, in D",
          [](auto& c) -> auto& { return c.obstacle.y; })
      .pair(
          "obstacle.speedRange", {0, 2, true, false},
          "range of the mean speed of one move, in D/U, drawn uniformly",
          [](auto& c) -> auto& { return c.obstacle.speedRange; }, "lo <= hi")
      .pair(
          "obstacle.yRange", {-1, 1}, "range of the move targets, in D, drawn uniformly",
          [](auto& c) -> auto& { return c.obstacle.yRange; }, "lo < hi")
      .number(
          "obstacle.minMoveTime", {0, 100, true, false}, "shortest duration of one move",
          [](auto& c) -> auto& { return c.obstacle.minMoveTime; })
      .number(
          "obstacle.pause", {0, 1000}, "intermittent mode: hold after the end of each move",
          [](auto& c) -> auto& { return c.obstacle.pause; })
      .number(
          "obstacle.sinusoidMean", {-1, 1}, "sinusoid mode: centre of the oscillation",
          [](auto& c) -> auto& { return c.obstacle.sinusoidMean; },
          "mean +- amplitude within [-1, 1]")
      .number(
          "obstacle.sinusoidAmplitude", {0, 1, true, false},
          "sinusoid mode: half the peak-to-peak motion",
          [](auto& c) -> auto& { return c.obstacle.sinusoidAmplitude; },
          "mean +- amplitude within [-1, 1]")
      .number(
          "obstacle.sinusoidPeriod", {0, 1000, true, false},
          "sinusoid mode: period T of y = mean + amplitude sin(2 pi (t - T/4) / T)",
          [](auto& c) -> auto& { return c.obstacle.sinusoidPeriod; })
      .number(
          "obstacle.inlineAmplitude", {0, 0.5},
          "in-line (x) oscillation x = A sin(2 pi f t), A in D, on top of the y motion (first "
          "quarter period a half-cosine ramp); 0 = none (validation: 0.14)",
          [](auto& c) -> auto& { return c.obstacle.inlineAmplitude; },
          "2 pi inlineAmplitude inlineFrequency <= 1")
      .number(
          "obstacle.inlineFrequency", {0, 10, true, false},
          "frequency f of the in-line oscillation, in U/D (validation: twice the shedding "
          "frequency)",
          [](auto& c) -> auto& { return c.obstacle.inlineFrequency; });

  s.object("agent", "the downstream, tapped cylinder")
      .number(
          "agent.y0", {-1, 1}, "position before the first command, in D",
          [](auto& c) -> auto& { return c.agent.y0; })
      .custom("agent.commands", "array of [tStart, tEnd, yTarget]",
              "tEnd > tStart >= previous tEnd, yTarget in [-1, 1]",
              "pre-scripted moves [tStart, tEnd, yTarget] (half-cosine profile)", readCommands,
              writeCommands)
      .boolean(
          "agent.waitForCommands",
          "the solver waits for the driver's next command instead of holding the last target",
          [](auto& c) -> auto& { return c.agent.waitForCommands; })
      .number(
          "agent.commandTimeout", {0, 86400, true, false},
          "wall seconds the solver waits for a command before failing",
          [](auto& c) -> auto& { return c.agent.commandTimeout; });

  s.object("solver", "PIMPLE settings (system/fvSolution)")
      .integer(
          "solver.nCorrectors", {1, 10}, "pressure correctors per step",
          [](auto& c) -> auto& { return c.solver.nCorrectors; })
      .integer(
          "solver.nOuterCorrectors", {1, 10}, "outer (PIMPLE) correctors per step",
          [](auto& c) -> auto& { return c.solver.nOuterCorrectors; })
      .number(
          "solver.pTolerance", {0, 1e-2, true, false}, "absolute tolerance of the pressure solver",
          [](auto& c) -> auto& { return c.solver.pTolerance; })
      .choice(
          "solver.ddtScheme", {"Euler", "backward"},
          "time derivative: Euler (first order, the overset tutorial's) or backward (second "
          "order; validation)",
          [](auto& c) -> auto& { return c.solver.ddtScheme; })
      .choice(
          "solver.oversetMethod", {"trackingInverseDistance", "inverseDistance"},
          "overset donor search: trackingInverseDistance (a voxel grid per mesh zone, ~1.8x "
          "faster) or inverseDistance (OpenFOAM's classic octree search); the same donors",
          [](auto& c) -> auto& { return c.solver.oversetMethod; });

  s.check(checkCrossFields);
  return s;
}

}  // namespace

const ConfigSchema<CaseConfig>& caseConfigSchema() {
  static const ConfigSchema<CaseConfig> schema = makeSchema();
  return schema;
}

CaseConfig parseCaseConfig(const nlohmann::json& root, const std::string& sourceName) {
  return caseConfigSchema().parse(root, sourceName);
}

CaseConfig loadCaseConfig(const std::string& path) { return caseConfigSchema().load(path); }

nlohmann::json toJson(const CaseConfig& c) { return caseConfigSchema().toJson(c); }

}  // namespace perceptfoam
