#include "driver/core/config_schema.hpp"

#include <fstream>
#include <sstream>

namespace perceptfoam::config_value {
namespace {

double integerValue(const json& v) {
  return v.is_number_unsigned() ? double(v.get<std::uint64_t>()) : double(v.get<std::int64_t>());
}

double inRange(double x, const std::string& name, const Interval& range,
               const ConfigSource& source) {
  if (!range.contains(x)) {
    source.fail("field '" + name + "' = " + formatNumber(x) + " is out of range " + range.text());
  }
  return x;
}

}  // namespace

double number(const json& v, const std::string& name, const Interval& range,
              const ConfigSource& source) {
  if (!v.is_number()) source.fail("field '" + name + "' must be a number");
  return inRange(v.get<double>(), name, range, source);
}

int integer(const json& v, const std::string& name, const Interval& range,
            const ConfigSource& source) {
  if (!v.is_number_integer()) source.fail("field '" + name + "' must be an integer");
  return int(inRange(integerValue(v), name, range, source));
}

std::uint64_t seed(const json& v, const std::string& name, const ConfigSource& source) {
  if (!v.is_number_integer()) source.fail("field '" + name + "' must be an integer");
  if (!v.is_number_unsigned()) {
    source.fail("field '" + name + "' = " + v.dump() + " is out of range (integer >= 0)");
  }
  return v.get<std::uint64_t>();
}

bool boolean(const json& v, const std::string& name, const ConfigSource& source) {
  if (!v.is_boolean()) source.fail("field '" + name + "' must be true or false");
  return v.get<bool>();
}

std::string choicesText(const std::vector<std::string>& choices) {
  std::string text = "one of: ";
  for (std::size_t i = 0; i < choices.size(); ++i) text += (i ? ", " : "") + choices[i];
  return text;
}

std::string choice(const json& v, const std::string& name, const std::vector<std::string>& choices,
                   const ConfigSource& source) {
  if (!v.is_string()) {
    source.fail("field '" + name + "' must be a string (" + choicesText(choices) + ")");
  }
  const std::string text = v.get<std::string>();
  for (const std::string& option : choices) {
    if (option == text) return text;
  }
  source.fail("field '" + name + "' = \"" + text + "\" is not allowed (" + choicesText(choices) +
              ")");
}

std::string text(const json& v, const std::string& name, const ConfigSource& source) {
  if (!v.is_string()) source.fail("field '" + name + "' must be a string");
  return v.get<std::string>();
}

std::vector<std::string> textList(const json& v, const std::string& name,
                                  const ConfigSource& source) {
  std::vector<std::string> out;
  if (!v.is_array()) source.fail("field '" + name + "' must be a list of strings");
  for (const json& item : v) {
    if (!item.is_string()) source.fail("field '" + name + "' must be a list of strings");
    out.push_back(item.get<std::string>());
  }
  return out;
}

std::array<double, 2> pair(const json& v, const std::string& name, const Interval& range,
                           const ConfigSource& source) {
  if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number()) {
    source.fail("field '" + name + "' must be an array of two numbers [lo, hi]");
  }
  std::array<double, 2> out{};
  for (std::size_t i = 0; i < 2; ++i) {
    out[i] = inRange(v[i].get<double>(), name + "[" + std::to_string(i) + "]", range, source);
  }
  return out;
}

std::vector<int> intList(const json& v, const std::string& name, const Interval& range,
                         const ConfigSource& source) {
  if (!v.is_array() || v.empty()) {
    source.fail("field '" + name + "' must be a non-empty array of integers");
  }
  std::vector<int> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::string itemName = name + "[" + std::to_string(i) + "]";
    if (!v[i].is_number_integer()) source.fail("field '" + itemName + "' must be an integer");
    out.push_back(int(inRange(integerValue(v[i]), itemName, range, source)));
  }
  return out;
}

void requireMultiple(const ConfigSource& source, const std::string& name, int value,
                     const std::string& divisorName, int divisor) {
  if (divisor != 0 && value % divisor == 0) return;
  source.fail("field '" + name + "' = " + std::to_string(value) + " must be a multiple of '" +
              divisorName + "' = " + std::to_string(divisor));
}

json readFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the configuration file");
  std::stringstream text;
  text << in.rdbuf();
  try {
    return json::parse(text.str(), nullptr, /*allow_exceptions=*/true, /*ignore_comments=*/true);
  } catch (const json::parse_error& error) {
    throw ConfigError(path + ": not valid JSON: " + error.what());
  }
}

}  // namespace perceptfoam::config_value
