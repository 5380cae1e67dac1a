// Number <-> text helpers shared by the driver's file formats and error messages.
//
// Every file the driver writes (command files, JSON) and every error message prints numbers the
// same way: integral values as plain integers ("0", "86400", "1000000"), everything else in the
// shortest form that reads back to the identical double ("0.3", "1e-06"). So a value written and
// read back is bit-identical, and a message quotes the value the user typed.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace perceptfoam {

// Shortest text that parses back to exactly `value`; integral values without exponent or dot.
std::string formatNumber(double value);

// The fields of a line separated by spaces, tabs (and a trailing '\r'), as views into `line`.
std::vector<std::string_view> splitWhitespace(std::string_view line);

// Parses the whole of `text` as a double (no leading/trailing characters allowed; "nan" and "inf"
// are accepted, so callers that need finite values check std::isfinite). nullopt on failure.
std::optional<double> parseDouble(std::string_view text);

// Parses the whole of `text` as a non-negative decimal integer. nullopt on failure or overflow.
std::optional<unsigned long long> parseUnsigned(std::string_view text);

// index * quantum, computed as index / (1/quantum) when 1/quantum is an integer, so that
// 3 * 0.1 gives 0.3 and not 0.30000000000000004. Times on a sampling or command grid use this.
double gridTime(long long index, double quantum);

// The interval "[lo, hi]", "(lo, hi]", "> lo", ... as printed in error messages and docs.
struct Interval {
  double lo;
  double hi;
  bool loOpen = false;
  bool hiOpen = false;

  bool contains(double x) const;
  std::string text() const;
};

}  // namespace perceptfoam
