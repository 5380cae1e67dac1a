// Helpers shared by the driver's unit tests.
#pragma once

#include <ostream>
#include <string>

#include "driver/move_command.hpp"
#include "driver/numbers.hpp"

namespace perceptfoam {

// So that GoogleTest prints commands as [tStart, tEnd, yTarget] instead of raw bytes.
inline void PrintTo(const MoveCommand& c, std::ostream* out) {
  *out << "[" << formatNumber(c.tStart) << ", " << formatNumber(c.tEnd) << ", "
       << formatNumber(c.yTarget) << "]";
}

}  // namespace perceptfoam
