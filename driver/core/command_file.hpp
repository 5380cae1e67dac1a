// The motion-command file of docs/formats.md (`<case>/commands/<body>.txt`, driver -> solver).
//
//   # perceptfoam motion commands v1
//   # seq  tStart  tEnd  yTarget
//   0  0  10  0
//   1  10  15  0.5
//
// The solver reads the file while the driver appends to it, so the writer only ever adds whole
// lines (one write() per batch, then fsync) and the readers ignore a last line that has no newline
// yet. Numbers are written in their shortest exact form (numbers.hpp), so parsing a written file
// gives back bit-identical commands.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "driver/core/move_command.hpp"

namespace perceptfoam {

// A malformed or rule-breaking command file or command. The message starts with "file:line: " for
// a bad line in a file, or "file: " otherwise.
class CommandFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// All complete commands of the file at `path` (index = seq). Comment lines ('#') and blank lines
// are skipped; a last line without a newline is ignored (it is still being written). Throws
// CommandFileError on the first bad line: wrong field count, a value that is not a number, seq not
// consecutive from 0, tEnd <= tStart, tStart < previous tEnd, yTarget outside [yMin, yMax].
std::vector<MoveCommand> parseCommandFile(const std::string& path, double yMin = -1.0,
                                          double yMax = 1.0);

// Cuts the file back to the commands that end at or before `time` (an environment returning to a
// state saved at that time); the file is rewritten atomically. Returns the number of commands
// removed. Only while no solver reads the file.
std::size_t truncateCommandFile(const std::string& path, double time, double yMin = -1.0,
                                double yMax = 1.0);

// One command as it appears in the file, without the newline: "3  10  15  0.5".
std::string formatCommandLine(std::uint64_t seq, const MoveCommand& command);

// Appends commands to a command file.
//  - If the file does not exist it is created with the two header lines (written to a temporary
//    file and renamed into place, so no reader ever sees a partial header).
//  - If it exists, it is parsed (and must be valid), seq continues after its last command, and a
//    trailing incomplete line (left by a writer that died mid-write) is cut off first.
// Every command is validated against the previous one before anything is written; a bad command
// throws CommandFileError and leaves the file unchanged.
class CommandFileWriter {
 public:
  explicit CommandFileWriter(std::string path, double yMin = -1.0, double yMax = 1.0);
  ~CommandFileWriter();
  CommandFileWriter(const CommandFileWriter&) = delete;
  CommandFileWriter& operator=(const CommandFileWriter&) = delete;
  CommandFileWriter(CommandFileWriter&& other) noexcept;
  CommandFileWriter& operator=(CommandFileWriter&& other) noexcept;

  // Appends one command (one line, write + fsync) and returns its seq.
  std::uint64_t append(const MoveCommand& command);
  // Appends several commands with a single write + fsync (all validated first).
  void append(const std::vector<MoveCommand>& commands);

  std::uint64_t nextSeq() const { return nextSeq_; }
  // The last command in the file (the one new commands must follow), if any.
  const std::optional<MoveCommand>& lastCommand() const { return last_; }
  const std::string& path() const { return path_; }

 private:
  void writeAll(const std::string& text);

  std::string path_;
  double yMin_;
  double yMax_;
  int fd_ = -1;
  std::uint64_t nextSeq_ = 0;
  std::optional<MoveCommand> last_;
};

}  // namespace perceptfoam
