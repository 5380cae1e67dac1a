// perceptfoam._core: the task of `driver rl` (driver/stages/rl_task_environment.hpp) for Python.
// python/perceptfoam/__init__.py puts Gymnasium's API over it; this file only converts: a JSON
// config in, numpy windows and dicts out, C++ errors to Python exceptions. The solver runs with the
// GIL released, so other Python threads go on while a move is simulated.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/core/config_schema.hpp"
#include "driver/core/environment.hpp"
#include "driver/core/run_lock.hpp"
#include "driver/stages/rl_task_environment.hpp"

namespace py = pybind11;
using perceptfoam::RlTaskEnvironment;
using perceptfoam::RlTaskStep;

namespace {

// (window, taps) float32, oldest frame first: one row per sample, one column per tap.
py::array_t<float> windowArray(const std::vector<std::vector<float>>& frames) {
  const py::ssize_t rows = py::ssize_t(frames.size());
  const py::ssize_t taps = rows ? py::ssize_t(frames.front().size()) : 0;
  py::array_t<float> a({rows, taps});
  auto view = a.mutable_unchecked<2>();
  for (py::ssize_t t = 0; t < rows; ++t)
    for (py::ssize_t i = 0; i < taps; ++i) view(t, i) = frames[size_t(t)][size_t(i)];
  return a;
}

py::object fromJson(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}

py::tuple reset(RlTaskEnvironment& env, bool restoreDeveloped) {
  std::vector<std::vector<float>> frames;
  {
    py::gil_scoped_release released;
    frames = env.reset(restoreDeveloped, std::cerr);
  }
  py::dict info;
  info["time"] = env.time();
  info["y"] = env.agentY();
  return py::make_tuple(windowArray(frames), info);
}

py::tuple step(RlTaskEnvironment& env, double x0, double x1) {
  RlTaskStep s;
  {
    py::gil_scoped_release released;
    s = env.step(x0, x1);
  }
  py::dict info;
  info["cd"] = s.cd;
  info["cl"] = s.cl;
  info["y"] = s.y;
  info["y_target"] = s.yTarget;
  info["time"] = s.time;
  info["duration"] = s.duration;
  info["samples"] = s.samples;
  info["reward_parts"] = fromJson(s.parts.toJson());
  return py::make_tuple(windowArray(s.window), s.reward, s.truncated, info);
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "PerceptFoam's rl task, one action at a time (use perceptfoam.make)";

  // ConfigError: a bad configuration, whose message names the field and its allowed values.
  // SolverError (SolverDiverged below it): the solver failed; the message carries its log's tail.
  static py::exception<perceptfoam::SolverError> solverError(m, "SolverError", PyExc_RuntimeError);
  static py::exception<perceptfoam::SolverDiverged> solverDiverged(m, "SolverDiverged",
                                                                   solverError.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const perceptfoam::ConfigError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const perceptfoam::SolverDiverged& e) {
      PyErr_SetString(solverDiverged.ptr(), e.what());
    } catch (const perceptfoam::SolverError& e) {
      PyErr_SetString(solverError.ptr(), e.what());
    }
  });

  // A config file as the driver reads its own (comments allowed): ValueError naming the file when
  // it cannot be opened or is not JSON.
  m.def(
      "read_config_file",
      [](const std::string& path) { return fromJson(perceptfoam::config_value::readFile(path)); },
      py::arg("path"), "-> the JSON value of a config file (comments allowed)");

  py::class_<RlTaskEnvironment>(m, "TaskEnvironment")
      .def(py::init([](const std::string& configJson, const std::string& source) {
             const nlohmann::json j = nlohmann::json::parse(configJson);
             return new RlTaskEnvironment(perceptfoam::parseRlTaskEnvironmentConfig(j, source));
           }),
           py::arg("config_json"), py::arg("source") = "perceptfoam.make config",
           "`source` (the config file, or \"perceptfoam.make config\") names it in errors")
      .def("reset", &reset, py::arg("restore_developed"),
           "-> (window, info): the episode's first state")
      .def("step", &step, py::arg("x0"), py::arg("x1"),
           "-> (window, reward, truncated, info): one action in policy units")
      .def("close", &RlTaskEnvironment::close,
           "stops the flow and releases OUT/<name>'s lock; reset and step then raise")
      .def_property_readonly("closed", &RlTaskEnvironment::closed)
      .def_property_readonly("time", &RlTaskEnvironment::time)
      .def_property_readonly("agent_y", &RlTaskEnvironment::agentY)
      .def_property_readonly("folder",
                             [](const RlTaskEnvironment& e) { return e.folder().string(); })
      .def_property_readonly_static("taps", [](py::object) { return RlTaskEnvironment::taps(); })
      .def_property_readonly("window",
                             [](const RlTaskEnvironment& e) { return e.config().task.window; })
      .def_property_readonly(
          "actions_per_episode",
          [](const RlTaskEnvironment& e) { return e.config().task.actionsPerEpisode; })
      .def_property_readonly("config", [](const RlTaskEnvironment& e) {
        nlohmann::json j = e.config().task.toJson();
        j["environment"] = e.config().environment;
        j["out"] = e.config().out.string();
        j["name"] = e.config().name;
        j["stallTimeout"] = e.config().stallTimeout;
        return fromJson(j);
      });
}
