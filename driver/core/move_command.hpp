// One commanded move of a cylinder in y, as in docs/formats.md (motion-command file).
//
// Kept in its own small header because three modules share it: the case configuration (the
// agent's pre-scripted commands), the trajectory generators, and the command-file reader/writer.
#pragma once

#include <string>

namespace perceptfoam {

// A move from the position at tStart to yTarget, reached at tEnd, along the half-cosine profile
// (zero velocity at both ends). A "hold" is a command whose target is the current position.
struct MoveCommand {
  double tStart = 0;
  double tEnd = 0;
  double yTarget = 0;

  bool operator==(const MoveCommand& other) const {
    return tStart == other.tStart && tEnd == other.tEnd && yTarget == other.yTarget;
  }
  bool operator!=(const MoveCommand& other) const { return !(*this == other); }
};

// The rules of docs/formats.md for one command, given the command before it (nullptr for the
// first): all three values finite, tEnd > tStart, tStart >= previous tEnd, yTarget in
// [yMin, yMax]. Returns "" when the command is valid, otherwise the reason, e.g.
// "tEnd 4 <= tStart 5" or "yTarget 1.5 is outside [-1, 1]". Callers prefix file:line or a field.
std::string moveCommandProblem(const MoveCommand& command, const MoveCommand* previous,
                               double yMin = -1.0, double yMax = 1.0);

}  // namespace perceptfoam
