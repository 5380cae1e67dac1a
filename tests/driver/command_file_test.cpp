#include "driver/core/command_file.hpp"

#include <gtest/gtest.h>

#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

const std::string kHeader = "# perceptfoam motion commands v1\n# seq  tStart  tEnd  yTarget\n";

// The message parseCommandFile throws for a file with `body` after the header, or "".
std::string parseError(const TempFolder& folder, const std::string& body, double yMin = -1,
                       double yMax = 1) {
  std::string path = folder.file("agent.txt");
  writeText(path, kHeader + body);
  try {
    parseCommandFile(path, yMin, yMax);
  } catch (const CommandFileError& error) {
    return error.what();
  }
  return "";
}

TEST(CommandFile, WriterCreatesTheDocumentedFormatAndRoundTripsExactly) {
  TempFolder folder;
  std::string path = folder.file("agent.txt");
  std::vector<MoveCommand> commands = {
      {0, 10, 0}, {10, 15, 0.5}, {15.1, 0.1 + 0.2 + 16, 1.0 / 3}, {20, 21.25, -0.75}};
  {
    CommandFileWriter writer(path);
    EXPECT_EQ(writer.nextSeq(), 0u);
    EXPECT_EQ(writer.append(commands[0]), 0u);
    EXPECT_EQ(writer.append(commands[1]), 1u);
    writer.append({commands[2], commands[3]});
    EXPECT_EQ(writer.nextSeq(), 4u);
  }
  EXPECT_EQ(readText(path), kHeader +
                                "0  0  10  0\n"
                                "1  10  15  0.5\n"
                                "2  15.1  16.3  0.3333333333333333\n"
                                "3  20  21.25  -0.75\n");
  std::vector<MoveCommand> parsed = parseCommandFile(path);
  ASSERT_EQ(parsed.size(), 4u);
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(parsed[i], commands[i]) << i;  // bit-identical
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST(CommandFile, ReopenedWriterContinuesTheSequence) {
  TempFolder folder;
  std::string path = folder.file("agent.txt");
  { CommandFileWriter(path).append(MoveCommand{0, 1, 0.25}); }
  CommandFileWriter writer(path);
  EXPECT_EQ(writer.nextSeq(), 1u);
  ASSERT_TRUE(writer.lastCommand().has_value());
  EXPECT_EQ(*writer.lastCommand(), (MoveCommand{0, 1, 0.25}));
  EXPECT_EQ(writer.append(MoveCommand{1, 2, 0}), 1u);
  EXPECT_EQ(parseCommandFile(path).size(), 2u);
  // The validation carries over the reopening: a move overlapping the old last one is refused.
  EXPECT_THROW(writer.append(MoveCommand{1.5, 3, 0}), CommandFileError);
}

TEST(CommandFile, WriterRejectsBadCommandsAndLeavesTheFileUnchanged) {
  TempFolder folder;
  std::string path = folder.file("agent.txt");
  CommandFileWriter writer(path);
  writer.append(MoveCommand{0, 4, 0.5});
  std::string before = readText(path);
  auto messageOf = [&](std::vector<MoveCommand> batch) -> std::string {
    try {
      writer.append(batch);
    } catch (const CommandFileError& error) {
      return error.what();
    }
    return "";
  };
  EXPECT_EQ(messageOf({{3, 6, 0}}),
            path +
                ": command seq 1 [3, 6, 0] rejected: tStart 3 < tEnd 4 of the previous command "
                "(moves must not overlap)");
  EXPECT_EQ(
      messageOf({{4, 4, 0}}),
      path + ": command seq 1 [4, 4, 0] rejected: tEnd 4 <= tStart 4 (a move must take time)");
  EXPECT_EQ(messageOf({{5, 6, 0}, {6, 7, -1.5}}),
            path + ": command seq 2 [6, 7, -1.5] rejected: yTarget -1.5 is outside [-1, 1]");
  EXPECT_EQ(readText(path), before);  // the good first command of the batch was not written either
  EXPECT_EQ(writer.nextSeq(), 1u);
}

TEST(CommandFile, IncompleteLastLineIsIgnoredAndCutBeforeAppending) {
  TempFolder folder;
  std::string path = folder.file("agent.txt");
  writeText(path, kHeader + "0  0  1  0.5\n1  1  2  0\n2  2  3");
  EXPECT_EQ(parseCommandFile(path).size(), 2u);
  writeText(path, kHeader + "0  0  1  0.5\nnot a command yet");
  EXPECT_EQ(parseCommandFile(path).size(), 1u);
  CommandFileWriter writer(path);
  EXPECT_EQ(writer.append(MoveCommand{1, 2, -0.5}), 1u);
  EXPECT_EQ(readText(path), kHeader + "0  0  1  0.5\n1  1  2  -0.5\n");
}

TEST(CommandFile, CommentsBlankLinesAndCarriageReturnsAreAccepted) {
  TempFolder folder;
  EXPECT_EQ(parseError(folder, "\n# a hand-written note\n0\t0 1 0.5\r\n   \n1 1 2 0\n"), "");
  EXPECT_EQ(parseCommandFile(folder.file("agent.txt")).size(), 2u);
}

TEST(CommandFile, EachBadLineIsReportedWithFileAndLine) {
  TempFolder folder;
  std::string p = folder.file("agent.txt");
  EXPECT_EQ(parseError(folder, "0  0  10\n"),
            p + ":3: expected 4 fields 'seq tStart tEnd yTarget', got 3");
  EXPECT_EQ(parseError(folder, "0 0 1 0 7\n"),
            p + ":3: expected 4 fields 'seq tStart tEnd yTarget', got 5");
  EXPECT_EQ(parseError(folder, "1 0 1 0\n"),
            p + ":3: seq 1, expected 0 (seq counts from 0 with no gaps)");
  EXPECT_EQ(parseError(folder, "0 0 1 0\n2 1 2 0\n"),
            p + ":4: seq 2, expected 1 (seq counts from 0 with no gaps)");
  EXPECT_EQ(parseError(folder, "0 0 1 0\n0 1 2 0\n"),
            p + ":4: seq 0, expected 1 (seq counts from 0 with no gaps)");
  EXPECT_EQ(parseError(folder, "x 0 1 0\n"), p + ":3: seq 'x' is not a non-negative integer");
  EXPECT_EQ(parseError(folder, "-1 0 1 0\n"), p + ":3: seq '-1' is not a non-negative integer");
  EXPECT_EQ(parseError(folder, "0 abc 1 0\n"), p + ":3: tStart 'abc' is not a number");
  EXPECT_EQ(parseError(folder, "0 0 1e 0\n"), p + ":3: tEnd '1e' is not a number");
  EXPECT_EQ(parseError(folder, "0 0 1 0.5x\n"), p + ":3: yTarget '0.5x' is not a number");
  EXPECT_EQ(parseError(folder, "0 nan 1 0\n"),
            p + ":3: tStart, tEnd and yTarget must be finite numbers");
  EXPECT_EQ(parseError(folder, "0 5 4 0\n"), p + ":3: tEnd 4 <= tStart 5 (a move must take time)");
  EXPECT_EQ(parseError(folder, "0 0 4 0\n\n1 3 6 0\n"),
            p + ":5: tStart 3 < tEnd 4 of the previous command (moves must not overlap)");
  EXPECT_EQ(parseError(folder, "0 0 4 1.5\n"), p + ":3: yTarget 1.5 is outside [-1, 1]");
  EXPECT_EQ(parseError(folder, "0 0 4 0.6\n", -0.5, 0.5),
            p + ":3: yTarget 0.6 is outside [-0.5, 0.5]");
  EXPECT_EQ(parseError(folder, "0 0 4 1\n1 4 6 -1\n"), "");  // the bounds themselves are allowed
}

TEST(CommandFile, MissingOrInvalidFilesFailClearly) {
  TempFolder folder;
  std::string p = folder.file("missing.txt");
  try {
    parseCommandFile(p);
    FAIL();
  } catch (const CommandFileError& error) {
    EXPECT_EQ(std::string(error.what()),
              p + ": cannot open motion-command file (No such file or directory)");
  }
  std::string bad = folder.file("bad.txt");
  writeText(bad, kHeader + "0 0 1 2\n");
  try {
    CommandFileWriter writer(bad);
    FAIL();
  } catch (const CommandFileError& error) {
    EXPECT_EQ(std::string(error.what()), bad + ":3: yTarget 2 is outside [-1, 1]");
  }
  EXPECT_THROW(CommandFileWriter(folder.file("no/such/folder/agent.txt")), CommandFileError);
}

}  // namespace
}  // namespace perceptfoam
