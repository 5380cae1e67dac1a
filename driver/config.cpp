#include "driver/config.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "driver/numbers.hpp"

namespace perceptfoam {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();

enum class Kind { Object, Number, OptionalNumber, Integer, Seed, Bool, Choice, Pair, Commands };

// One row of the field table. The parser takes ranges and choices from here, so the table that
// users read is the table that is enforced.
struct FieldSpec {
  std::string name;
  Kind kind;
  Interval range;                    // Number, OptionalNumber, Integer, Pair elements
  std::vector<std::string> choices;  // Choice
  std::string extraRule;             // cross-field rule, printed after the range
  std::string meaning;
};

const std::vector<FieldSpec>& fieldSpecs() {
  static const std::vector<FieldSpec> specs = {
      {"preset",
       Kind::Choice,
       {},
       {"small", "medium", "paperCoarse", "paperFine"},
       "",
       "mesh preset: small (~10k cells, CI and demos) up to the paper's fine mesh"},
      {"geometry",
       Kind::Choice,
       {},
       {"twoCylinder", "singleCylinder"},
       "",
       "twoCylinder (obstacle + agent) or singleCylinder (validation; the one cylinder is tapped)"},
      {"Re", Kind::Number, {10, 300}, {}, "", "Reynolds number U D / nu (U = D = 1)"},
      {"spacing", Kind::Number, {5, 10}, {}, "", "agent centre x minus obstacle centre x, in D"},
      {"maxCourant",
       Kind::Number,
       {0, 1, true, false},
       {},
       "",
       "largest Courant number the time step may reach"},
      {"deltaT",
       Kind::OptionalNumber,
       {0, kInf, true, false},
       {},
       "must divide sampleInterval",
       "fixed time step; null = derived from the preset and maxCourant"},
      {"sampleInterval",
       Kind::Number,
       {0.01, 10},
       {},
       "",
       "pressure-tap sampling interval (0.1 = the paper's 10 Hz)"},
      {"endTime", Kind::Number, {0, 1e6, true, false}, {}, "", "simulated time units to run"},
      {"writeInterval",
       Kind::Number,
       {0, 1e6, true, false},
       {},
       "multiple of sampleInterval",
       "interval of OpenFOAM's field writes (restart points)"},
      {"nTaps", Kind::Integer, {8, 2000}, {}, "", "pressure taps round the agent cylinder"},
      {"startupKick",
       Kind::Object,
       {},
       {},
       "",
       "up-and-back bump of a fixed obstacle that starts vortex shedding early"},
      {"startupKick.enabled",
       Kind::Bool,
       {},
       {},
       "",
       "apply the bump (only when obstacle.mode is fixed)"},
      {"startupKick.start", Kind::Number, {0, kInf}, {}, "", "time the bump starts"},
      {"startupKick.amplitude",
       Kind::Number,
       {0, 1},
       {},
       "",
       "peak displacement in D (towards +y, or -y where +y would leave [-1, 1])"},
      {"startupKick.duration",
       Kind::Number,
       {0, 100, true, false},
       {},
       "",
       "time for the whole bump (two half-cosine moves of duration/2)"},
      {"obstacle", Kind::Object, {}, {}, "", "motion of the upstream cylinder"},
      {"obstacle.mode",
       Kind::Choice,
       {},
       {"fixed", "random", "intermittent", "sinusoid"},
       "",
       "fixed at y; random chain of moves; intermittent = random with a pause after each move; "
       "one-sided sinusoid"},
      {"obstacle.seed",
       Kind::Seed,
       {0, kInf},
       {},
       "",
       "seed of the random and intermittent trajectories"},
      {"obstacle.y", Kind::Number, {-1, 1}, {}, "", "position in fixed mode, in D"},
      {"obstacle.speedRange",
       Kind::Pair,
       {0, 2, true, false},
       {},
       "lo <= hi",
       "range of the mean speed of one move, in D/U, drawn uniformly"},
      {"obstacle.yRange",
       Kind::Pair,
       {-1, 1},
       {},
       "lo < hi",
       "range of the move targets, in D, drawn uniformly"},
      {"obstacle.minMoveTime",
       Kind::Number,
       {0, 100, true, false},
       {},
       "",
       "shortest duration of one move"},
      {"obstacle.pause",
       Kind::Number,
       {0, 1000},
       {},
       "",
       "intermittent mode: hold after the end of each move"},
      {"obstacle.sinusoidMean",
       Kind::Number,
       {-1, 1},
       {},
       "mean +- amplitude within [-1, 1]",
       "sinusoid mode: centre of the oscillation"},
      {"obstacle.sinusoidAmplitude",
       Kind::Number,
       {0, 1, true, false},
       {},
       "mean +- amplitude within [-1, 1]",
       "sinusoid mode: half the peak-to-peak motion"},
      {"obstacle.sinusoidPeriod",
       Kind::Number,
       {0, 1000, true, false},
       {},
       "",
       "sinusoid mode: period T of y = mean + amplitude sin(2 pi (t - T/4) / T)"},
      {"obstacle.inlineAmplitude",
       Kind::Number,
       {0, 0.5},
       {},
       "2 pi inlineAmplitude inlineFrequency <= 1",
       "in-line (x) oscillation x = A sin(2 pi f t), A in D, on top of the y motion (first "
       "quarter period a half-cosine ramp); 0 = none (validation: 0.14)"},
      {"obstacle.inlineFrequency",
       Kind::Number,
       {0, 10, true, false},
       {},
       "",
       "frequency f of the in-line oscillation, in U/D (validation: twice the shedding "
       "frequency)"},
      {"agent", Kind::Object, {}, {}, "", "the downstream, tapped cylinder"},
      {"agent.y0", Kind::Number, {-1, 1}, {}, "", "position before the first command, in D"},
      {"agent.commands",
       Kind::Commands,
       {-1, 1},
       {},
       "tEnd > tStart >= previous tEnd, yTarget in [-1, 1]",
       "pre-scripted moves [tStart, tEnd, yTarget] (half-cosine profile)"},
      {"agent.waitForCommands",
       Kind::Bool,
       {},
       {},
       "",
       "the solver waits for the driver's next command instead of holding the last target"},
      {"agent.commandTimeout",
       Kind::Number,
       {0, 86400, true, false},
       {},
       "",
       "wall seconds the solver waits for a command before failing"},
      {"solver", Kind::Object, {}, {}, "", "PIMPLE settings (system/fvSolution)"},
      {"solver.nCorrectors", Kind::Integer, {1, 10}, {}, "", "pressure correctors per step"},
      {"solver.nOuterCorrectors",
       Kind::Integer,
       {1, 10},
       {},
       "",
       "outer (PIMPLE) correctors per step"},
      {"solver.pTolerance",
       Kind::Number,
       {0, 1e-2, true, false},
       {},
       "",
       "absolute tolerance of the pressure solver"},
      {"solver.ddtScheme",
       Kind::Choice,
       {},
       {"Euler", "backward"},
       "",
       "time derivative: Euler (first order, the overset tutorial's) or backward (second "
       "order; validation)"},
      {"solver.oversetMethod",
       Kind::Choice,
       {},
       {"trackingInverseDistance", "inverseDistance"},
       "",
       "overset donor search: trackingInverseDistance (a voxel grid per mesh zone, ~1.8x "
       "faster) or inverseDistance (OpenFOAM's classic octree search); the same donors"},
  };
  return specs;
}

const FieldSpec& specOf(const std::string& name) {
  for (const FieldSpec& spec : fieldSpecs()) {
    if (spec.name == name) return spec;
  }
  throw std::logic_error("config field '" + name + "' is not in the field table");
}

std::string allowedText(const FieldSpec& spec) {
  std::string text;
  switch (spec.kind) {
    case Kind::Object:
      return "object";
    case Kind::Bool:
      return "true or false";
    case Kind::Choice:
      text = "one of: ";
      for (size_t i = 0; i < spec.choices.size(); ++i) {
        text += (i ? ", " : "") + spec.choices[i];
      }
      return text;
    case Kind::Seed:
      return "integer >= 0";
    case Kind::OptionalNumber:
      text = "null or " + spec.range.text();
      break;
    case Kind::Pair:
      text = "each in " + spec.range.text();
      break;
    case Kind::Commands:
      return spec.extraRule;
    default:
      text = spec.range.text();
  }
  if (!spec.extraRule.empty()) text += ", " + spec.extraRule;
  return text;
}

std::string typeText(Kind kind) {
  switch (kind) {
    case Kind::Object:
      return "object";
    case Kind::Number:
      return "number";
    case Kind::OptionalNumber:
      return "number or null";
    case Kind::Integer:
    case Kind::Seed:
      return "integer";
    case Kind::Bool:
      return "boolean";
    case Kind::Choice:
      return "string";
    case Kind::Pair:
      return "[number, number]";
    case Kind::Commands:
      return "array of [tStart, tEnd, yTarget]";
  }
  return "";
}

std::string fullName(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

// Reads one JSON object level; knows the source name for messages.
class Reader {
 public:
  explicit Reader(const std::string& source) : source_(source) {}

  [[noreturn]] void fail(const std::string& message) const {
    throw ConfigError(source_ + ": " + message);
  }

  // Rejects keys that are not fields at this level, listing the ones that are.
  void checkKeys(const json& object, const std::string& prefix) const {
    for (auto it = object.begin(); it != object.end(); ++it) {
      std::string name = fullName(prefix, it.key());
      bool known = false;
      for (const FieldSpec& spec : fieldSpecs()) known = known || spec.name == name;
      if (known) continue;
      std::string allowed;
      for (const FieldSpec& spec : fieldSpecs()) {
        std::string parent = spec.name.substr(
            0, spec.name.rfind('.') == std::string::npos ? 0 : spec.name.rfind('.'));
        if (parent == prefix) {
          allowed += (allowed.empty() ? "" : ", ") +
                     spec.name.substr(parent.empty() ? 0 : parent.size() + 1);
        }
      }
      fail("unknown field '" + name + "' (allowed: " + allowed + ")");
    }
  }

  const json* object(const json& parent, const std::string& prefix, const char* key) const {
    const json* value = find(parent, key);
    if (value == nullptr) return nullptr;
    std::string name = fullName(prefix, key);
    if (!value->is_object()) fail("field '" + name + "' must be an object");
    checkKeys(*value, name);
    return value;
  }

  void number(const json& parent, const std::string& prefix, const char* key, double& out) const {
    const json* value = find(parent, key);
    if (value == nullptr) return;
    std::string name = fullName(prefix, key);
    if (!value->is_number()) fail("field '" + name + "' must be a number");
    out = checkRange(name, value->get<double>(), specOf(name).range);
  }

  void optionalNumber(const json& parent, const std::string& prefix, const char* key,
                      std::optional<double>& out) const {
    const json* value = find(parent, key);
    if (value == nullptr) return;
    std::string name = fullName(prefix, key);
    if (value->is_null()) {
      out.reset();
      return;
    }
    if (!value->is_number()) fail("field '" + name + "' must be a number or null");
    out = checkRange(name, value->get<double>(), specOf(name).range);
  }

  void integer(const json& parent, const std::string& prefix, const char* key, int& out) const {
    const json* value = find(parent, key);
    if (value == nullptr) return;
    std::string name = fullName(prefix, key);
    if (!value->is_number_integer()) fail("field '" + name + "' must be an integer");
    double asDouble = value->is_number_unsigned() ? double(value->get<std::uint64_t>())
                                                  : double(value->get<std::int64_t>());
    out = int(checkRange(name, asDouble, specOf(name).range));
  }

  void seed(const json& parent, const std::string& prefix, const char* key,
            std::uint64_t& out) const {
    const json* value = find(parent, key);
    if (value == nullptr) return;
    std::string name = fullName(prefix, key);
    if (!value->is_number_integer()) fail("field '" + name + "' must be an integer");
    if (!value->is_number_unsigned()) {
      fail("field '" + name + "' = " + value->dump() + " is out of range (integer >= 0)");
    }
    out = value->get<std::uint64_t>();
  }

  void boolean(const json& parent, const std::string& prefix, const char* key, bool& out) const {
    const json* value = find(parent, key);
    if (value == nullptr) return;
    std::string name = fullName(prefix, key);
    if (!value->is_boolean()) fail("field '" + name + "' must be true or false");
    out = value->get<bool>();
  }

  void choice(const json& parent, const std::string& prefix, const char* key,
              std::string& out) const {
    const json* value = find(parent, key);
    if (value == nullptr) return;
    std::string name = fullName(prefix, key);
    const FieldSpec& spec = specOf(name);
    if (!value->is_string())
      fail("field '" + name + "' must be a string (" + allowedText(spec) + ")");
    std::string text = value->get<std::string>();
    for (const std::string& option : spec.choices) {
      if (option == text) {
        out = text;
        return;
      }
    }
    fail("field '" + name + "' = \"" + text + "\" is not allowed (" + allowedText(spec) + ")");
  }

  void pair(const json& parent, const std::string& prefix, const char* key,
            std::array<double, 2>& out) const {
    const json* value = find(parent, key);
    if (value == nullptr) return;
    std::string name = fullName(prefix, key);
    if (!value->is_array() || value->size() != 2 || !(*value)[0].is_number() ||
        !(*value)[1].is_number()) {
      fail("field '" + name + "' must be an array of two numbers [lo, hi]");
    }
    const Interval& range = specOf(name).range;
    for (size_t i = 0; i < 2; ++i) {
      out[i] = checkRange(name + "[" + std::to_string(i) + "]", (*value)[i].get<double>(), range);
    }
  }

  void commands(const json& parent, const std::string& prefix, const char* key,
                std::vector<MoveCommand>& out) const {
    const json* value = find(parent, key);
    if (value == nullptr) return;
    std::string name = fullName(prefix, key);
    if (!value->is_array())
      fail("field '" + name + "' must be an array of [tStart, tEnd, yTarget]");
    const Interval& yRange = specOf(name).range;
    out.clear();
    for (size_t i = 0; i < value->size(); ++i) {
      const json& item = (*value)[i];
      std::string itemName = name + "[" + std::to_string(i) + "]";
      if (!item.is_array() || item.size() != 3 || !item[0].is_number() || !item[1].is_number() ||
          !item[2].is_number()) {
        fail("field '" + itemName + "' must be an array of three numbers [tStart, tEnd, yTarget]");
      }
      MoveCommand command{item[0].get<double>(), item[1].get<double>(), item[2].get<double>()};
      std::string problem =
          moveCommandProblem(command, out.empty() ? nullptr : &out.back(), yRange.lo, yRange.hi);
      if (!problem.empty()) fail("field '" + itemName + "' = " + item.dump() + ": " + problem);
      out.push_back(command);
    }
  }

 private:
  static const json* find(const json& parent, const char* key) {
    auto it = parent.find(key);
    return it == parent.end() ? nullptr : &*it;
  }

  double checkRange(const std::string& name, double value, const Interval& range) const {
    if (!range.contains(value)) {
      fail("field '" + name + "' = " + formatNumber(value) + " is out of range " + range.text());
    }
    return value;
  }

  const std::string& source_;
};

void checkCrossFields(const CaseConfig& c, const Reader& reader) {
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

}  // namespace

CaseConfig parseCaseConfig(const nlohmann::json& root, const std::string& sourceName) {
  Reader r(sourceName);
  if (!root.is_object()) r.fail("the configuration must be a JSON object { ... }");
  r.checkKeys(root, "");

  CaseConfig c;
  r.choice(root, "", "preset", c.preset);
  r.choice(root, "", "geometry", c.geometry);
  r.number(root, "", "Re", c.Re);
  r.number(root, "", "spacing", c.spacing);
  r.number(root, "", "maxCourant", c.maxCourant);
  r.optionalNumber(root, "", "deltaT", c.deltaT);
  r.number(root, "", "sampleInterval", c.sampleInterval);
  r.number(root, "", "endTime", c.endTime);
  r.number(root, "", "writeInterval", c.writeInterval);
  r.integer(root, "", "nTaps", c.nTaps);

  if (const json* kick = r.object(root, "", "startupKick")) {
    StartupKickConfig& k = c.startupKick;
    r.boolean(*kick, "startupKick", "enabled", k.enabled);
    r.number(*kick, "startupKick", "start", k.start);
    r.number(*kick, "startupKick", "amplitude", k.amplitude);
    r.number(*kick, "startupKick", "duration", k.duration);
  }
  if (const json* obstacle = r.object(root, "", "obstacle")) {
    ObstacleConfig& o = c.obstacle;
    const std::string p = "obstacle";
    r.choice(*obstacle, p, "mode", o.mode);
    r.seed(*obstacle, p, "seed", o.seed);
    r.number(*obstacle, p, "y", o.y);
    r.pair(*obstacle, p, "speedRange", o.speedRange);
    r.pair(*obstacle, p, "yRange", o.yRange);
    r.number(*obstacle, p, "minMoveTime", o.minMoveTime);
    r.number(*obstacle, p, "pause", o.pause);
    r.number(*obstacle, p, "sinusoidMean", o.sinusoidMean);
    r.number(*obstacle, p, "sinusoidAmplitude", o.sinusoidAmplitude);
    r.number(*obstacle, p, "sinusoidPeriod", o.sinusoidPeriod);
    r.number(*obstacle, p, "inlineAmplitude", o.inlineAmplitude);
    r.number(*obstacle, p, "inlineFrequency", o.inlineFrequency);
  }
  if (const json* agent = r.object(root, "", "agent")) {
    AgentConfig& a = c.agent;
    r.number(*agent, "agent", "y0", a.y0);
    r.commands(*agent, "agent", "commands", a.commands);
    r.boolean(*agent, "agent", "waitForCommands", a.waitForCommands);
    r.number(*agent, "agent", "commandTimeout", a.commandTimeout);
  }
  if (const json* solver = r.object(root, "", "solver")) {
    SolverConfig& s = c.solver;
    r.integer(*solver, "solver", "nCorrectors", s.nCorrectors);
    r.integer(*solver, "solver", "nOuterCorrectors", s.nOuterCorrectors);
    r.number(*solver, "solver", "pTolerance", s.pTolerance);
    r.choice(*solver, "solver", "ddtScheme", s.ddtScheme);
    r.choice(*solver, "solver", "oversetMethod", s.oversetMethod);
  }
  checkCrossFields(c, r);
  return c;
}

CaseConfig loadCaseConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the configuration file");
  std::stringstream text;
  text << in.rdbuf();
  json root;
  try {
    root = json::parse(text.str(), nullptr, /*allow_exceptions=*/true, /*ignore_comments=*/true);
  } catch (const json::parse_error& error) {
    throw ConfigError(path + ": not valid JSON: " + error.what());
  }
  return parseCaseConfig(root, path);
}

nlohmann::json toJson(const CaseConfig& c) {
  json commands = json::array();
  for (const MoveCommand& m : c.agent.commands) commands.push_back({m.tStart, m.tEnd, m.yTarget});
  const ObstacleConfig& o = c.obstacle;
  return {
      {"preset", c.preset},
      {"geometry", c.geometry},
      {"Re", c.Re},
      {"spacing", c.spacing},
      {"maxCourant", c.maxCourant},
      {"deltaT", c.deltaT ? json(*c.deltaT) : json(nullptr)},
      {"sampleInterval", c.sampleInterval},
      {"endTime", c.endTime},
      {"writeInterval", c.writeInterval},
      {"nTaps", c.nTaps},
      {"startupKick",
       {{"enabled", c.startupKick.enabled},
        {"start", c.startupKick.start},
        {"amplitude", c.startupKick.amplitude},
        {"duration", c.startupKick.duration}}},
      {"obstacle",
       {{"mode", o.mode},
        {"seed", o.seed},
        {"y", o.y},
        {"speedRange", {o.speedRange[0], o.speedRange[1]}},
        {"yRange", {o.yRange[0], o.yRange[1]}},
        {"minMoveTime", o.minMoveTime},
        {"pause", o.pause},
        {"sinusoidMean", o.sinusoidMean},
        {"sinusoidAmplitude", o.sinusoidAmplitude},
        {"sinusoidPeriod", o.sinusoidPeriod},
        {"inlineAmplitude", o.inlineAmplitude},
        {"inlineFrequency", o.inlineFrequency}}},
      {"agent",
       {{"y0", c.agent.y0},
        {"commands", commands},
        {"waitForCommands", c.agent.waitForCommands},
        {"commandTimeout", c.agent.commandTimeout}}},
      {"solver",
       {{"nCorrectors", c.solver.nCorrectors},
        {"nOuterCorrectors", c.solver.nOuterCorrectors},
        {"pTolerance", c.solver.pTolerance},
        {"ddtScheme", c.solver.ddtScheme},
        {"oversetMethod", c.solver.oversetMethod}}},
  };
}

std::vector<ConfigFieldDoc> caseConfigFieldDocs() {
  const json defaults = toJson(CaseConfig{});
  std::vector<ConfigFieldDoc> docs;
  for (const FieldSpec& spec : fieldSpecs()) {
    std::string pointer = "/" + spec.name;
    for (char& ch : pointer) ch = ch == '.' ? '/' : ch;
    std::string defaultText =
        spec.kind == Kind::Object ? "" : defaults.at(json::json_pointer(pointer)).dump();
    docs.push_back({spec.name, typeText(spec.kind), defaultText, allowedText(spec), spec.meaning});
  }
  return docs;
}

std::string caseConfigFieldTable() {
  std::string table = "| field | type | default | allowed | meaning |\n|---|---|---|---|---|\n";
  for (const ConfigFieldDoc& d : caseConfigFieldDocs()) {
    table += "| `" + d.name + "` | " + d.type + " | " +
             (d.defaultValue.empty() ? "" : "`" + d.defaultValue + "`") + " | " + d.allowed +
             " | " + d.meaning + " |\n";
  }
  return table;
}

}  // namespace perceptfoam
