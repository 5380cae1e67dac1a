#include "driver/fluid/flow_factory.hpp"

#include <algorithm>
#include <cmath>

#include "driver/core/numbers.hpp"
#include "driver/fluid/case_config.hpp"
#include "driver/fluid/case_writer.hpp"
#include "driver/fluid/openfoam_environment.hpp"
#include "driver/fluid/synthetic_environment.hpp"
#include "driver/fluid/trajectory.hpp"

namespace perceptfoam {
namespace fs = std::filesystem;

namespace {

// The case config of the flow a spec names, without its agent: mesh, Re, the obstacle's motion.
CaseConfig flowCaseConfig(const FlowSpec& spec) {
  CaseConfig c;
  c.preset = spec.mesh;
  c.Re = spec.Re;
  c.endTime = 1e7;        // the driver, not endTime, ends the run
  c.writeInterval = 1e7;  // states are written when the driver asks (writeAndStop)
  if (spec.obstacleMode != "fixed") {
    c.obstacle.mode = spec.obstacleMode;
    c.obstacle.seed = spec.obstacleSeed;
    // A moving obstacle's commands are written up to obstacleUntil, where its case ends.
    c.endTime = spec.obstacleUntil;
    c.writeInterval = spec.obstacleUntil;
  }
  return c;
}

}  // namespace

std::function<double(double)> FlowFactory::obstaclePosition() const {
  const auto trajectory =
      std::make_shared<HalfCosineTrajectory>(obstacleCommands(flowCaseConfig(spec_)), 0.0);
  return [trajectory](double t) { return trajectory->position(std::max(0.0, t)); };
}

std::unique_ptr<FluidEnvironment> FlowFactory::make(const fs::path& dir) const {
  if (spec_.environment == "synthetic") {
    if (spec_.obstacleMode == "fixed") return std::make_unique<SyntheticEnvironment>(dir);
    return std::make_unique<SyntheticEnvironment>(dir, 200, 0.1, obstaclePosition());
  }
  SolverRunOptions solver;
  solver.stallTimeout = spec_.stallTimeout;
  solver.executor = spec_.executor;
  auto env = std::make_unique<OpenFoamEnvironment>(dir, solver);
  env->setKeptSavedStates(1);  // a run returns only to its last saved state
  return env;
}

void FlowFactory::writeDevelopingCase(const fs::path& dir) const {
  if (spec_.environment != "openfoam") return;
  fs::remove_all(dir);  // an unfinished attempt
  CaseConfig c = flowCaseConfig(spec_);
  c.agent.waitForCommands = true;
  writeCase(c, dir, defaultCaseWriterOptions());
}

void FlowFactory::fork(const fs::path& from, const fs::path& to, double time) const {
  fs::remove_all(to);
  fs::create_directories(to);
  for (const fs::directory_entry& entry : fs::directory_iterator(from)) {
    const std::string name = entry.path().filename().string();
    if (name == "postProcessing" || name.rfind("log.", 0) == 0) continue;
    const std::optional<double> t = parseDouble(name);
    if (t && *t != 0.0 && std::abs(*t - time) > kTimeTolerance) continue;
    fs::copy(entry.path(), to / name, fs::copy_options::recursive);
  }
}

void FlowFactory::snapshot(const fs::path& from, const fs::path& to, double time) const {
  if (spec_.environment != "openfoam") return;
  for (const char* name : {"system", "constant", "caseEnvironment", "case.foam"})
    fs::copy(from / name, to / name, fs::copy_options::recursive);
  for (const TimeFolder& folder : timeFolders(from))
    if (std::abs(folder.time - time) < kTimeTolerance)
      fs::copy(folder.path, to / folder.path.filename(), fs::copy_options::recursive);
}

}  // namespace perceptfoam
