#include "driver/core/command_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <string_view>

#include "driver/core/file_util.hpp"
#include "driver/core/numbers.hpp"

namespace perceptfoam {
namespace {

const char* const kHeader =
    "# perceptfoam motion commands v1\n"
    "# seq  tStart  tEnd  yTarget\n";

// Parses the complete lines of `text`. `completeBytes` receives the length of the prefix made of
// complete lines (everything up to and including the last newline).
std::vector<MoveCommand> parseCommandText(const std::string& text, const std::string& path,
                                          double yMin, double yMax, size_t* completeBytes) {
  std::vector<MoveCommand> commands;
  size_t lineStart = 0;
  size_t lineNumber = 0;
  auto fail = [&](const std::string& reason) {
    throw CommandFileError(path + ":" + std::to_string(lineNumber) + ": " + reason);
  };
  while (true) {
    size_t newline = text.find('\n', lineStart);
    if (newline == std::string::npos) break;  // no newline yet: still being written
    ++lineNumber;
    std::string_view line(text.data() + lineStart, newline - lineStart);
    lineStart = newline + 1;

    std::vector<std::string_view> fields = splitWhitespace(line);
    if (fields.empty() || fields[0].front() == '#') continue;
    if (fields.size() != 4) {
      fail("expected 4 fields 'seq tStart tEnd yTarget', got " + std::to_string(fields.size()));
    }
    std::optional<unsigned long long> seq = parseUnsigned(fields[0]);
    if (!seq) fail("seq '" + std::string(fields[0]) + "' is not a non-negative integer");
    if (*seq != commands.size()) {
      fail("seq " + std::to_string(*seq) + ", expected " + std::to_string(commands.size()) +
           " (seq counts from 0 with no gaps)");
    }
    const char* names[3] = {"tStart", "tEnd", "yTarget"};
    double values[3];
    for (int i = 0; i < 3; ++i) {
      std::optional<double> value = parseDouble(fields[size_t(i) + 1]);
      if (!value)
        fail(std::string(names[i]) + " '" + std::string(fields[size_t(i) + 1]) +
             "' is not a number");
      values[i] = *value;
    }
    MoveCommand command{values[0], values[1], values[2]};
    std::string problem =
        moveCommandProblem(command, commands.empty() ? nullptr : &commands.back(), yMin, yMax);
    if (!problem.empty()) fail(problem);
    commands.push_back(command);
  }
  if (completeBytes != nullptr) *completeBytes = lineStart;
  return commands;
}

}  // namespace

std::vector<MoveCommand> parseCommandFile(const std::string& path, double yMin, double yMax) {
  std::string text;
  try {
    text = readWholeFile(path, "motion-command file");
  } catch (const std::runtime_error& error) {
    throw CommandFileError(error.what());
  }
  return parseCommandText(text, path, yMin, yMax, nullptr);
}

std::string formatCommandLine(std::uint64_t seq, const MoveCommand& command) {
  return std::to_string(seq) + "  " + formatNumber(command.tStart) + "  " +
         formatNumber(command.tEnd) + "  " + formatNumber(command.yTarget);
}

std::size_t truncateCommandFile(const std::string& path, double time, double yMin, double yMax) {
  const std::vector<MoveCommand> commands = parseCommandFile(path, yMin, yMax);
  std::string text = kHeader;
  std::size_t kept = 0;
  for (const MoveCommand& command : commands) {
    // Commands end on sample times; a tolerance far below one time step absorbs the rounding
    // of a time read back from a folder name.
    if (command.tEnd > time + 1e-6) break;
    text += formatCommandLine(kept++, command) + "\n";
  }
  try {
    writeFileAtomically(path, text);
  } catch (const std::runtime_error& error) {
    throw CommandFileError(error.what());
  }
  return commands.size() - kept;
}

CommandFileWriter::CommandFileWriter(std::string path, double yMin, double yMax)
    : path_(std::move(path)), yMin_(yMin), yMax_(yMax) {
  struct stat info;
  if (::stat(path_.c_str(), &info) != 0) {
    if (errno != ENOENT) {
      throw CommandFileError(path_ + ": cannot access motion-command file (" +
                             systemErrorText(errno) + ")");
    }
    try {
      writeFileAtomically(path_, kHeader);
    } catch (const std::runtime_error& error) {
      throw CommandFileError(error.what());
    }
  }
  fd_ = ::open(path_.c_str(), O_RDWR | O_APPEND | O_CLOEXEC);
  if (fd_ < 0) {
    throw CommandFileError(path_ + ": cannot open motion-command file for appending (" +
                           systemErrorText(errno) + ")");
  }
  std::string text;
  size_t completeBytes = 0;
  std::vector<MoveCommand> existing;
  try {
    text = readWholeFile(path_, "motion-command file");
    existing = parseCommandText(text, path_, yMin_, yMax_, &completeBytes);
  } catch (const std::runtime_error& error) {
    ::close(fd_);
    fd_ = -1;
    throw CommandFileError(error.what());
  }
  if (completeBytes < text.size()) {
    // A writer died in the middle of a line; appending after it would glue two lines together.
    if (::ftruncate(fd_, off_t(completeBytes)) != 0) {
      int error = errno;
      ::close(fd_);
      fd_ = -1;
      throw CommandFileError(path_ + ": cannot cut off the incomplete last line (" +
                             systemErrorText(error) + ")");
    }
  }
  if (text.empty()) writeAll(kHeader);  // an existing empty file gets its header
  nextSeq_ = existing.size();
  if (!existing.empty()) last_ = existing.back();
}

CommandFileWriter::~CommandFileWriter() {
  if (fd_ >= 0) ::close(fd_);
}

CommandFileWriter::CommandFileWriter(CommandFileWriter&& other) noexcept
    : path_(std::move(other.path_)),
      yMin_(other.yMin_),
      yMax_(other.yMax_),
      fd_(other.fd_),
      nextSeq_(other.nextSeq_),
      last_(other.last_) {
  other.fd_ = -1;
}

CommandFileWriter& CommandFileWriter::operator=(CommandFileWriter&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    path_ = std::move(other.path_);
    yMin_ = other.yMin_;
    yMax_ = other.yMax_;
    fd_ = other.fd_;
    nextSeq_ = other.nextSeq_;
    last_ = other.last_;
    other.fd_ = -1;
  }
  return *this;
}

std::uint64_t CommandFileWriter::append(const MoveCommand& command) {
  std::uint64_t seq = nextSeq_;
  append(std::vector<MoveCommand>{command});
  return seq;
}

void CommandFileWriter::append(const std::vector<MoveCommand>& commands) {
  if (fd_ < 0) throw CommandFileError(path_ + ": writer is closed");
  std::string text;
  std::optional<MoveCommand> previous = last_;
  std::uint64_t seq = nextSeq_;
  for (const MoveCommand& command : commands) {
    std::string problem =
        moveCommandProblem(command, previous ? &*previous : nullptr, yMin_, yMax_);
    if (!problem.empty()) {
      throw CommandFileError(path_ + ": command seq " + std::to_string(seq) + " [" +
                             formatNumber(command.tStart) + ", " + formatNumber(command.tEnd) +
                             ", " + formatNumber(command.yTarget) + "] rejected: " + problem);
    }
    text += formatCommandLine(seq++, command) + "\n";
    previous = command;
  }
  if (text.empty()) return;
  writeAll(text);
  nextSeq_ = seq;
  last_ = previous;
}

void CommandFileWriter::writeAll(const std::string& text) {
  size_t written = 0;
  while (written < text.size()) {
    ssize_t n = ::write(fd_, text.data() + written, text.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      int error = errno;
      // Cut a partial write back off so the file keeps only whole lines.
      struct stat info;
      if (written > 0 && ::fstat(fd_, &info) == 0) {
        (void)::ftruncate(fd_, info.st_size - off_t(written));
      }
      throw CommandFileError(path_ + ": cannot append (" + systemErrorText(error) + ")");
    }
    written += size_t(n);
  }
  if (::fsync(fd_) != 0) {
    throw CommandFileError(path_ + ": fsync failed (" + systemErrorText(errno) + ")");
  }
}

}  // namespace perceptfoam
