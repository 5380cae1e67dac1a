#include "driver/core/sample_file.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

constexpr int kTaps = 8;

std::string header(int nTaps = kTaps, const std::string& interval = "0.1") {
  return "# perceptfoam pressure samples v1\n"
         "# agentPatch agent obstaclePatch obstacle nTaps " +
         std::to_string(nTaps) + " interval " + interval +
         "\n"
         "# tap i at theta_i = 2 pi i / nTaps from the upstream stagnation point, "
         "counter-clockwise\n"
         "# columns: time agentY obstacleY agentCd agentCl obstacleCd obstacleCl p_0 ... p_7\n";
}

// A value that tells which run (a solver before or after a restart) wrote which sample.
double value(int run, long long index, int column) { return run * 1000.0 + index + column / 64.0; }

std::string line(int run, long long index) {
  std::string text = formatNumber(double(index) / 10);  // time, exactly as a solver prints it
  for (int column = 1; column < 7 + kTaps; ++column)
    text += " " + formatNumber(value(run, index, column));
  return text + "\n";
}

std::string lines(int run, long long first, long long last) {
  std::string text;
  for (long long i = first; i <= last; ++i) text += line(run, i);
  return text;
}

void expectFrom(const Sample& sample, int run, long long index) {
  EXPECT_DOUBLE_EQ(sample.time, double(index) / 10);
  EXPECT_EQ(sample.agentY, value(run, index, 1)) << "t = " << sample.time;
  EXPECT_EQ(sample.obstacleCl, value(run, index, 6));
  ASSERT_EQ(sample.p.size(), size_t(kTaps));
  EXPECT_EQ(sample.p[0], value(run, index, 7));
  EXPECT_EQ(sample.p[7], value(run, index, 14));
}

std::string parseError(const TempFolder& folder, const std::string& text) {
  std::string path = folder.file("samples.dat");
  writeText(path, text);
  try {
    parseSampleFile(path);
  } catch (const SampleFileError& error) {
    return error.what();
  }
  return "";
}

TEST(SampleFile, ParsesHeaderAndSamplesAndIgnoresAnUnfinishedLastLine) {
  TempFolder folder;
  std::string path = folder.file("samples.dat");
  writeText(path, header() + lines(1, 1, 3) + "0.4 1 2 3");
  SampleFile file = parseSampleFile(path);
  EXPECT_EQ(file.header.nTaps, kTaps);
  EXPECT_EQ(file.header.interval, 0.1);
  EXPECT_EQ(file.header.agentPatch, "agent");
  EXPECT_EQ(file.header.obstaclePatch, "obstacle");
  ASSERT_EQ(file.samples.size(), 3u);
  for (int i = 0; i < 3; ++i) expectFrom(file.samples[size_t(i)], 1, i + 1);
}

TEST(SampleFile, SingleCylinderNanColumnsAreAccepted) {
  TempFolder folder;
  std::string path = folder.file("samples.dat");
  writeText(path,
            "# perceptfoam pressure samples v1\n# agentPatch obstacle nTaps 8 interval 0.1\n"
            "0.1 0 nan 1.3 0.01 nan nan 1 0.5 0 -0.5 -1 -0.5 0 0.5\n");
  SampleFile file = parseSampleFile(path);
  EXPECT_EQ(file.header.agentPatch, "obstacle");
  EXPECT_EQ(file.header.obstaclePatch, "");
  ASSERT_EQ(file.samples.size(), 1u);
  EXPECT_TRUE(std::isnan(file.samples[0].obstacleY));
  EXPECT_EQ(file.samples[0].agentCd, 1.3);
  EXPECT_EQ(file.samples[0].p[4], -1);
}

TEST(SampleFile, MalformedLinesNameFileAndLine) {
  TempFolder folder;
  std::string p = folder.file("samples.dat");
  std::string good = line(1, 1);
  EXPECT_EQ(parseError(folder, header() + good + "0.2 1 2 3\n"),
            p + ":6: expected 15 columns (time agentY obstacleY agentCd agentCl obstacleCd "
                "obstacleCl p_0 .. p_7), got 4");
  EXPECT_EQ(parseError(folder, header() + "0.1 0 0 1 0 1 0 1 x 1 1 1 1 1 1\n"),
            p + ":5: column 9 (p_1) 'x' is not a number");
  EXPECT_EQ(parseError(folder, header() + "0.1 0 0 1 0 1 0 1 1 1 1 1 1 1 1e\n"),
            p + ":5: column 15 (p_7) '1e' is not a number");
  EXPECT_EQ(parseError(folder, header() + "0.15 0 0 1 0 1 0 1 1 1 1 1 1 1 1\n"),
            p + ":5: time 0.15 is not a multiple of the interval 0.1");
  EXPECT_EQ(parseError(folder, "# perceptfoam pressure samples v1\n" + good),
            p + ":2: data before the header line with nTaps and interval");
  EXPECT_EQ(parseError(folder, "# perceptfoam pressure samples v2\n"),
            p + ":1: unsupported sample-file version (this driver reads v1)");
  EXPECT_EQ(parseError(folder, "# agentPatch agent nTaps 8\n"),
            p + ":1: header line needs both 'nTaps N' and 'interval X'");
  EXPECT_EQ(parseError(folder, "# agentPatch a nTaps eight interval 0.1\n"),
            p + ":1: nTaps 'eight' is not an integer in [1, 100000]");
  EXPECT_EQ(parseError(folder, "# no header here\n"),
            p + ": no header line with nTaps and interval");
  std::string missing = folder.file("none.dat");
  try {
    parseSampleFile(missing);
    FAIL();
  } catch (const SampleFileError& error) {
    EXPECT_EQ(std::string(error.what()),
              missing + ": cannot open pressure-sample file (No such file or directory)");
  }
}

TEST(MergedSamples, RestartHasNoGapAndNoDuplicateAndTheLaterRunWins) {
  TempFolder folder;
  // Run 1 started at 0 and was killed at 7.3; it had last written fields at 5. Run 2 restarted
  // from 5 and ran to 10.
  writeText(folder.file("0/samples.dat"), header() + lines(1, 1, 73) + "7.4 0 0");
  writeText(folder.file("5/samples.dat"), header() + lines(2, 51, 100));
  writeText(folder.file("notATime/samples.dat"), "garbage\n");  // not a start-time folder
  MergedSamples merged = readMergedSamples(folder.path());
  EXPECT_EQ(merged.header.nTaps, kTaps);
  ASSERT_EQ(merged.files.size(), 2u);
  EXPECT_EQ(merged.files[0], folder.file("0/samples.dat"));
  EXPECT_TRUE(merged.gaps.empty());
  ASSERT_EQ(merged.samples.size(), 100u);
  for (long long i = 1; i <= 100; ++i) {
    const Sample& sample = merged.samples[size_t(i - 1)];
    EXPECT_EQ(sampleIndex(sample.time, 0.1), i);
    expectFrom(sample, i <= 50 ? 1 : 2, i);
  }
  EXPECT_NO_THROW(requireNoSampleGaps(merged, "case"));
}

TEST(MergedSamples, AbandonedTailIsDroppedEvenBeforeTheNewRunReachesIt) {
  TempFolder folder;
  writeText(folder.file("0/samples.dat"), header() + lines(1, 1, 73));
  writeText(folder.file("5/samples.dat"), header() + lines(2, 51, 55));  // still running
  MergedSamples merged = readMergedSamples(folder.path());
  ASSERT_EQ(merged.samples.size(), 55u);
  expectFrom(merged.samples.back(), 2, 55);
  EXPECT_TRUE(merged.gaps.empty());
}

TEST(MergedSamples, GapsAreReported) {
  TempFolder folder;
  writeText(folder.file("0/samples.dat"), header() + lines(1, 1, 30));
  writeText(folder.file("5/samples.dat"), header() + lines(2, 51, 60) + lines(2, 62, 70));
  MergedSamples merged = readMergedSamples(folder.path());
  ASSERT_EQ(merged.gaps.size(), 2u);
  EXPECT_EQ(merged.gaps[0].first, 31);
  EXPECT_EQ(merged.gaps[0].last, 50);
  EXPECT_EQ(merged.gaps[1].first, 61);
  EXPECT_EQ(merged.gaps[1].last, 61);
  try {
    requireNoSampleGaps(merged, "run1");
    FAIL();
  } catch (const SampleFileError& error) {
    EXPECT_EQ(std::string(error.what()),
              "run1: 2 gap(s) in the samples: t = 3.1 .. 5 (20 missing), t = 6.1 .. 6.1 (1 "
              "missing)");
  }
}

TEST(MergedSamples, InconsistentFilesAndMissingFoldersFail) {
  TempFolder folder;
  writeText(folder.file("0/samples.dat"), header() + lines(1, 1, 3));
  writeText(folder.file("0.3/samples.dat"), header(16) + "");
  try {
    readMergedSamples(folder.path());
    FAIL();
  } catch (const SampleFileError& error) {
    EXPECT_EQ(std::string(error.what()), folder.file("0.3/samples.dat") +
                                             ": nTaps 16 interval 0.1 differ from nTaps 8 " +
                                             "interval 0.1 in " + folder.file("0/samples.dat"));
  }
  EXPECT_THROW(readMergedSamples(folder.file("nope")), SampleFileError);
  TempFolder empty;
  MergedSamples none = readMergedSamples(empty.path());
  EXPECT_TRUE(none.samples.empty());
  EXPECT_EQ(none.header.nTaps, 0);
}

TEST(SampleTail, FollowsPartialLinesAndRestarts) {
  TempFolder folder;
  SampleTail tail(folder.path());
  EXPECT_TRUE(tail.poll().empty());  // nothing yet
  std::string first = folder.file("0/samples.dat");
  std::string text = header() + lines(1, 1, 10);
  writeText(first, text.substr(0, 40));  // half of the first header line
  EXPECT_TRUE(tail.poll().empty());
  writeText(first, text + line(1, 11).substr(0, 20));
  std::vector<Sample> got = tail.poll();
  ASSERT_EQ(got.size(), 10u);
  expectFrom(got[9], 1, 10);
  EXPECT_EQ(tail.header().nTaps, kTaps);
  EXPECT_TRUE(tail.poll().empty());
  text += lines(1, 11, 60);
  writeText(first, text);
  got = tail.poll();
  ASSERT_EQ(got.size(), 50u);
  expectFrom(got.front(), 1, 11);

  // The solver dies after 7.3 (unseen by the tail) and is restarted from its write at 5.
  writeText(first, text + lines(1, 61, 73));
  writeText(folder.file("5/samples.dat"), header() + lines(2, 51, 80));
  got = tail.poll();
  ASSERT_EQ(got.size(), 20u);  // 6.1 .. 8.0, each once, from the restarted run
  for (size_t i = 0; i < got.size(); ++i) expectFrom(got[i], 2, 61 + long(i));
  EXPECT_EQ(*tail.lastIndex(), 80);
  EXPECT_TRUE(tail.poll().empty());
}

TEST(SampleTail, StartingLateReadsTheMergedHistoryInOrder) {
  TempFolder folder;
  writeText(folder.file("0/samples.dat"), header() + lines(1, 1, 73));
  writeText(folder.file("5/samples.dat"), header() + lines(2, 51, 80));
  SampleTail tail(folder.path());
  std::vector<Sample> got = tail.poll();
  ASSERT_EQ(got.size(), 80u);
  for (long long i = 1; i <= 80; ++i) expectFrom(got[size_t(i - 1)], i <= 50 ? 1 : 2, i);
}

TEST(SampleTail, ReplacedFileIsReadAgainWithoutRepeats) {
  TempFolder folder;
  std::string file = folder.file("0/samples.dat");
  writeText(file, header() + lines(1, 1, 20));
  SampleTail tail(folder.path());
  EXPECT_EQ(tail.poll().size(), 20u);
  writeText(file, header() + lines(2, 1, 5));  // a new run from 0 overwrote the file
  EXPECT_TRUE(tail.poll().empty());
  writeText(file, header() + lines(2, 1, 25));
  std::vector<Sample> got = tail.poll();
  ASSERT_EQ(got.size(), 5u);
  expectFrom(got[0], 2, 21);
}

}  // namespace
}  // namespace perceptfoam

namespace perceptfoam {
namespace {

// p_i = a cos(theta_i) + b sin(theta_i) + c on a circle of diameter 1: the force per unit span is
// pi (a, b) / 2, over 1/2 U^2 D the coefficients (pi a, pi b); a constant adds nothing.
TEST(PressureCoefficients, TapIntegralOfAFirstHarmonicIsPiTimesItsAmplitudes) {
  const double pi = std::acos(-1.0);
  for (int n : {8, 200}) {
    std::vector<double> p(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      const double theta = 2 * pi * i / n;
      p[std::size_t(i)] = 0.7 * std::cos(theta) - 0.3 * std::sin(theta) + 2.5 +
                          0.4 * std::cos(2 * theta);  // a second harmonic adds nothing either
    }
    const PressureCoefficients c = pressureCoefficientsFromTaps(p);
    EXPECT_NEAR(c.cd, pi * 0.7, 1e-12) << n << " taps";
    EXPECT_NEAR(c.cl, -pi * 0.3, 1e-12) << n << " taps";
  }
}

}  // namespace
}  // namespace perceptfoam
