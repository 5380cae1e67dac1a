// One declarative table per configuration: every field's (dotted) name, the member it fills, its
// kind, its range or choices, and one line of what it means. Parsing, toJson, `--help-config` and
// docs/config.md all come from that table, so what a user reads is what the parser enforces and a
// field is written once (its default is the struct's member initialiser).
//
//   struct Demo { double Re = 100; struct { int n = 2; } solver; };
//   ConfigSchema<Demo> schema("demo");
//   schema.number("Re", {10, 300}, "Reynolds number", [](auto& c) -> auto& { return c.Re; })
//       .object("solver", "PIMPLE settings")
//       .integer("solver.n", {1, 10}, "correctors", [](auto& c) -> auto& { return c.solver.n; });
//   Demo d = schema.parse(json, "demo.json");   // errors: "demo.json: field 'Re' = 5 is out of
//                                               //          range [10, 300]"
//
// The accessor is a generic lambda returning a reference, so the one declaration serves reading
// (non-const config) and writing (const config). Rules that tie fields together are `check`s run
// after every field is read. Every error is a ConfigError naming the file, the field and what is
// allowed; unknown fields are errors listing the known ones at that level.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "driver/core/numbers.hpp"

namespace perceptfoam {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The file (or option) a configuration is read from: every error starts with its name.
class ConfigSource {
 public:
  explicit ConfigSource(std::string name) : name_(std::move(name)) {}
  [[noreturn]] void fail(const std::string& message) const {
    throw ConfigError(name_ + ": " + message);
  }
  const std::string& name() const { return name_; }

 private:
  std::string name_;
};

// One row of the documentation: `--help-config` and docs/config.md print these.
struct ConfigFieldDoc {
  std::string name;          // dotted path, e.g. "obstacle.speedRange"
  std::string type;          // "number", "integer", "boolean", "string", "object", ...
  std::string defaultValue;  // JSON text of the default ("" for objects)
  std::string allowed;       // range or choices, e.g. "[10, 300]", "one of: fixed, random"
  std::string meaning;
};

// Readers of one JSON value of a field; each fails naming the field and its allowed values.
namespace config_value {
using nlohmann::json;
double number(const json& v, const std::string& name, const Interval& range,
              const ConfigSource& source);
int integer(const json& v, const std::string& name, const Interval& range,
            const ConfigSource& source);
std::uint64_t seed(const json& v, const std::string& name, const ConfigSource& source);
bool boolean(const json& v, const std::string& name, const ConfigSource& source);
std::string choice(const json& v, const std::string& name, const std::vector<std::string>& choices,
                   const ConfigSource& source);
std::string text(const json& v, const std::string& name, const ConfigSource& source);
std::vector<std::string> textList(const json& v, const std::string& name,
                                  const ConfigSource& source);
std::array<double, 2> pair(const json& v, const std::string& name, const Interval& range,
                           const ConfigSource& source);
std::vector<int> intList(const json& v, const std::string& name, const Interval& range,
                         const ConfigSource& source);
std::string choicesText(const std::vector<std::string>& choices);  // "one of: a, b"
// Cross-field rule: fails with "field 'a' = 7 must be a multiple of 'b' = 2" unless b | a.
void requireMultiple(const ConfigSource& source, const std::string& name, int value,
                     const std::string& divisorName, int divisor);
// The JSON object of a config file (comments allowed): ConfigError "<path>: cannot open the
// configuration file" / "<path>: not valid JSON: ...".
json readFile(const std::string& path);
}  // namespace config_value

template <class Config>
class ConfigSchema {
 public:
  using json = nlohmann::json;

  // `what` names the configuration in the message for a non-object root ("the <what> must be a
  // JSON object").
  explicit ConfigSchema(std::string what = "config") : what_(std::move(what)) {}

  // A nested object: its fields are declared with names "<name>.<field>".
  ConfigSchema& object(std::string name, std::string meaning) {
    return add({std::move(name), "object", "object", std::move(meaning), nullptr, nullptr});
  }

  template <class Get>
  ConfigSchema& number(std::string name, Interval range, std::string meaning, Get get,
                       std::string rule = "") {
    return add({name, "number", withRule(range.text(), rule), std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  get(c) = config_value::number(v, name, range, s);
                },
                [=](const Config& c) { return json(get(c)); }});
  }

  // A number or null (std::optional<double>).
  template <class Get>
  ConfigSchema& optionalNumber(std::string name, Interval range, std::string meaning, Get get,
                               std::string rule = "") {
    return add({name, "number or null", withRule("null or " + range.text(), rule),
                std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  if (v.is_null()) {
                    get(c).reset();
                    return;
                  }
                  if (!v.is_number()) s.fail("field '" + name + "' must be a number or null");
                  get(c) = config_value::number(v, name, range, s);
                },
                [=](const Config& c) { return get(c) ? json(*get(c)) : json(nullptr); }});
  }

  template <class Get>
  ConfigSchema& integer(std::string name, Interval range, std::string meaning, Get get,
                        std::string rule = "") {
    return add({name, "integer", withRule(range.text(), rule), std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  get(c) = config_value::integer(v, name, range, s);
                },
                [=](const Config& c) { return json(get(c)); }});
  }

  // A non-negative 64-bit integer (random seeds).
  template <class Get>
  ConfigSchema& seed(std::string name, std::string meaning, Get get) {
    return add({name, "integer", "integer >= 0", std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  get(c) = config_value::seed(v, name, s);
                },
                [=](const Config& c) { return json(get(c)); }});
  }

  template <class Get>
  ConfigSchema& boolean(std::string name, std::string meaning, Get get) {
    return add({name, "boolean", "true or false", std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  get(c) = config_value::boolean(v, name, s);
                },
                [=](const Config& c) { return json(get(c)); }});
  }

  template <class Get>
  ConfigSchema& choice(std::string name, std::vector<std::string> choices, std::string meaning,
                       Get get) {
    return add({name, "string", config_value::choicesText(choices), std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  get(c) = config_value::choice(v, name, choices, s);
                },
                [=](const Config& c) { return json(get(c)); }});
  }

  // Any string.
  template <class Get>
  ConfigSchema& text(std::string name, std::string meaning, Get get) {
    return add({name, "string", "any text", std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  get(c) = config_value::text(v, name, s);
                },
                [=](const Config& c) { return json(get(c)); }});
  }

  template <class Get>
  ConfigSchema& textList(std::string name, std::string meaning, Get get) {
    return add({name, "array of strings", "any strings", std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  get(c) = config_value::textList(v, name, s);
                },
                [=](const Config& c) { return json(get(c)); }});
  }

  // [lo, hi] (std::array<double, 2>), each element in `range`.
  template <class Get>
  ConfigSchema& pair(std::string name, Interval range, std::string meaning, Get get,
                     std::string rule = "") {
    return add({name, "[number, number]", withRule("each in " + range.text(), rule),
                std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  get(c) = config_value::pair(v, name, range, s);
                },
                [=](const Config& c) {
                  return json::array({get(c)[0], get(c)[1]});
                }});
  }

  // A non-empty array of integers (std::vector<int>), each in `range`.
  template <class Get>
  ConfigSchema& intList(std::string name, Interval range, std::string meaning, Get get) {
    return add({name, "array of integers", "integers, each in " + range.text(), std::move(meaning),
                [=](Config& c, const json& v, const ConfigSource& s) {
                  get(c) = config_value::intList(v, name, range, s);
                },
                [=](const Config& c) { return json(get(c)); }});
  }

  // A field with its own reader and writer (a list of moves, ...): `type` and `allowed` are what
  // the documentation prints.
  ConfigSchema& custom(std::string name, std::string type, std::string allowed, std::string meaning,
                       std::function<void(Config&, const json&, const ConfigSource&)> read,
                       std::function<json(const Config&)> write) {
    return add({std::move(name), std::move(type), std::move(allowed), std::move(meaning),
                std::move(read), std::move(write)});
  }

  // A rule over several fields, checked after all of them are read.
  ConfigSchema& check(std::function<void(const Config&, const ConfigSource&)> rule) {
    checks_.push_back(std::move(rule));
    return *this;
  }

  // The fields of `root` override those of `base`.
  Config parse(const json& root, const std::string& sourceName, Config base = Config{}) const {
    const ConfigSource source(sourceName);
    if (!root.is_object()) source.fail("the " + what_ + " must be a JSON object");
    checkKeys(root, "", source);
    for (const Field& field : fields_) {
      const json* value = find(root, field.name);
      if (value == nullptr) continue;
      if (!field.read) {  // an object
        if (!value->is_object()) source.fail("field '" + field.name + "' must be an object");
        checkKeys(*value, field.name, source);
        continue;
      }
      field.read(base, *value, source);
    }
    for (const auto& rule : checks_) rule(base, source);
    return base;
  }

  Config load(const std::string& path, Config base = Config{}) const {
    return parse(config_value::readFile(path), path, std::move(base));
  }

  // Every field, objects nested: feeding it back to parse gives the same config.
  json toJson(const Config& config) const {
    json out = json::object();
    for (const Field& field : fields_) {
      json& slot = out[json::json_pointer(pointerOf(field.name))];
      slot = field.write ? field.write(config) : json::object();
    }
    return out;
  }

  // Defaults are those of `defaults` (a preset, or Config{}).
  std::vector<ConfigFieldDoc> docs(const Config& defaults = Config{}) const {
    std::vector<ConfigFieldDoc> rows;
    for (const Field& f : fields_) {
      rows.push_back(
          {f.name, f.type, f.write ? f.write(defaults).dump() : "", f.allowed, f.meaning});
    }
    return rows;
  }

  // The documentation as a Markdown table (header row included), one line per field.
  std::string markdownTable(const Config& defaults = Config{}) const {
    std::string table = "| field | type | default | allowed | meaning |\n|---|---|---|---|---|\n";
    for (const ConfigFieldDoc& d : docs(defaults)) {
      table += "| `" + d.name + "` | " + d.type + " | " +
               (d.defaultValue.empty() ? "" : "`" + d.defaultValue + "`") + " | " + d.allowed +
               " | " + d.meaning + " |\n";
    }
    return table;
  }

  // `--help-config`: one field per entry, its default and allowed values, then its meaning.
  std::string helpText(const Config& defaults = Config{}) const {
    std::string text;
    for (const ConfigFieldDoc& d : docs(defaults)) {
      text += d.name + (d.defaultValue.empty() ? " (" : " (default " + d.defaultValue + "; ") +
              d.allowed + ")\n    " + d.meaning + "\n";
    }
    return text;
  }

 private:
  struct Field {
    std::string name;
    std::string type;
    std::string allowed;
    std::string meaning;
    std::function<void(Config&, const json&, const ConfigSource&)> read;  // null: an object
    std::function<json(const Config&)> write;                             // null: an object
  };

  ConfigSchema& add(Field field) {
    fields_.push_back(std::move(field));
    return *this;
  }

  static std::string withRule(std::string allowed, const std::string& rule) {
    return rule.empty() ? allowed : allowed + ", " + rule;
  }

  static std::string pointerOf(std::string name) {
    for (char& ch : name) ch = ch == '.' ? '/' : ch;
    return "/" + name;
  }

  static std::string parentOf(const std::string& name) {
    const auto dot = name.rfind('.');
    return dot == std::string::npos ? "" : name.substr(0, dot);
  }

  // The value of a dotted field in `root`, or null when absent.
  static const json* find(const json& root, const std::string& name) {
    const json* node = &root;
    std::size_t start = 0;
    while (true) {
      const std::size_t dot = name.find('.', start);
      const std::string key = name.substr(start, dot == std::string::npos ? dot : dot - start);
      if (!node->is_object()) return nullptr;
      auto it = node->find(key);
      if (it == node->end()) return nullptr;
      node = &*it;
      if (dot == std::string::npos) return node;
      start = dot + 1;
    }
  }

  // Rejects keys of `object` (at dotted level `prefix`) that are no field, listing those that are.
  void checkKeys(const json& object, const std::string& prefix, const ConfigSource& source) const {
    for (auto it = object.begin(); it != object.end(); ++it) {
      const std::string name = prefix.empty() ? it.key() : prefix + "." + it.key();
      bool known = false;
      for (const Field& f : fields_) known = known || f.name == name;
      if (known) continue;
      std::string allowed;
      for (const Field& f : fields_) {
        if (parentOf(f.name) != prefix) continue;
        allowed +=
            (allowed.empty() ? "" : ", ") + f.name.substr(prefix.empty() ? 0 : prefix.size() + 1);
      }
      source.fail("unknown field '" + name + "' (allowed: " + allowed + ")");
    }
  }

  std::string what_;
  std::vector<Field> fields_;
  std::vector<std::function<void(const Config&, const ConfigSource&)>> checks_;
};

}  // namespace perceptfoam
