#include "driver/core/numbers.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <system_error>

namespace perceptfoam {

std::string formatNumber(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  // Integral values up to 2^53 print exactly with %.0f; this avoids "1e+06" for a round million.
  if (value == std::floor(value) && std::fabs(value) < 9.007199254740992e15) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.0f", value);
    std::string text = buffer;
    return text == "-0" ? "0" : text;
  }
  char buffer[64];
  auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

std::optional<double> parseDouble(std::string_view text) {
  if (text.empty()) return std::nullopt;
  // from_chars rejects a leading '+', which hand-written files may contain.
  if (text.front() == '+') text.remove_prefix(1);
  double value = 0;
  auto result = std::from_chars(text.data(), text.data() + text.size(), value);
  if (result.ec != std::errc() || result.ptr != text.data() + text.size()) return std::nullopt;
  return value;
}

std::optional<unsigned long long> parseUnsigned(std::string_view text) {
  if (text.empty()) return std::nullopt;
  unsigned long long value = 0;
  auto result = std::from_chars(text.data(), text.data() + text.size(), value);
  if (result.ec != std::errc() || result.ptr != text.data() + text.size()) return std::nullopt;
  return value;
}

double gridTime(long long index, double quantum) {
  double inverse = 1.0 / quantum;
  double perUnit = std::round(inverse);
  if (perUnit >= 1 && std::fabs(inverse - perUnit) < 1e-9 * inverse) {
    return double(index) / perUnit;
  }
  return double(index) * quantum;
}

bool Interval::contains(double x) const {
  if (std::isnan(x)) return false;
  bool aboveLo = loOpen ? x > lo : x >= lo;
  bool belowHi = hiOpen ? x < hi : x <= hi;
  return aboveLo && belowHi;
}

std::string Interval::text() const {
  bool noLo = std::isinf(lo) && lo < 0;
  bool noHi = std::isinf(hi) && hi > 0;
  if (noLo && noHi) return "any number";
  if (noHi) return (loOpen ? "> " : ">= ") + formatNumber(lo);
  if (noLo) return (hiOpen ? "< " : "<= ") + formatNumber(hi);
  return std::string(loOpen ? "(" : "[") + formatNumber(lo) + ", " + formatNumber(hi) +
         (hiOpen ? ")" : "]");
}

std::vector<std::string_view> splitWhitespace(std::string_view line) {
  std::vector<std::string_view> fields;
  size_t i = 0;
  auto isSpace = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  while (i < line.size()) {
    while (i < line.size() && isSpace(line[i])) ++i;
    size_t start = i;
    while (i < line.size() && !isSpace(line[i])) ++i;
    if (i > start) fields.push_back(line.substr(start, i - start));
  }
  return fields;
}

}  // namespace perceptfoam
