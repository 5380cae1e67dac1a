#include "driver/core/move_command.hpp"

#include <cmath>

#include "driver/core/numbers.hpp"

namespace perceptfoam {

std::string moveCommandProblem(const MoveCommand& command, const MoveCommand* previous, double yMin,
                               double yMax) {
  if (!std::isfinite(command.tStart) || !std::isfinite(command.tEnd) ||
      !std::isfinite(command.yTarget)) {
    return "tStart, tEnd and yTarget must be finite numbers";
  }
  if (!(command.tEnd > command.tStart)) {
    return "tEnd " + formatNumber(command.tEnd) + " <= tStart " + formatNumber(command.tStart) +
           " (a move must take time)";
  }
  if (previous != nullptr && command.tStart < previous->tEnd) {
    return "tStart " + formatNumber(command.tStart) + " < tEnd " + formatNumber(previous->tEnd) +
           " of the previous command (moves must not overlap)";
  }
  if (!(command.yTarget >= yMin && command.yTarget <= yMax)) {
    return "yTarget " + formatNumber(command.yTarget) + " is outside [" + formatNumber(yMin) +
           ", " + formatNumber(yMax) + "]";
  }
  return "";
}

}  // namespace perceptfoam
