#include "driver/fluid/trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

constexpr double kPi = 3.14159265358979323846;

// True when t is a multiple of q to round-off.
bool onGrid(double t, double q = 0.1) { return std::fabs(t / q - std::round(t / q)) < 1e-9; }

TEST(HalfCosine, EndpointsMidpointAndHolds) {
  std::vector<MoveCommand> commands = {{2, 6, 1.0}, {8, 10, -0.5}};
  double y0 = 0.25;
  EXPECT_EQ(halfCosinePosition(commands, y0, -1), 0.25);         // before the first command: y0
  EXPECT_EQ(halfCosinePosition(commands, y0, 2), 0.25);          // start of the move
  EXPECT_DOUBLE_EQ(halfCosinePosition(commands, y0, 4), 0.625);  // midpoint: halfway
  EXPECT_EQ(halfCosinePosition(commands, y0, 6), 1.0);           // end: the target exactly
  EXPECT_EQ(halfCosinePosition(commands, y0, 7), 1.0);           // gap: hold
  EXPECT_DOUBLE_EQ(halfCosinePosition(commands, y0, 9), 0.25);   // second move starts from 1.0
  EXPECT_EQ(halfCosinePosition(commands, y0, 10), -0.5);
  EXPECT_EQ(halfCosinePosition(commands, y0, 1e6), -0.5);  // after the last: hold
  // The profile itself at a quarter of the move.
  double s = 0.25;
  EXPECT_NEAR(halfCosinePosition(commands, y0, 3), 0.25 + 0.75 * (1 - std::cos(kPi * s)) / 2,
              1e-15);
}

TEST(HalfCosine, VelocityIsZeroAtBothEndsAndMatchesTheDerivative) {
  std::vector<MoveCommand> commands = {{0, 4, 1.0}};
  HalfCosineTrajectory trajectory(commands, -1.0);
  EXPECT_EQ(trajectory.velocity(0), 0.0);
  EXPECT_EQ(trajectory.velocity(4), 0.0);
  EXPECT_EQ(trajectory.velocity(5), 0.0);
  EXPECT_EQ(trajectory.velocity(-1), 0.0);
  EXPECT_NEAR(trajectory.velocity(1e-9), 0.0, 1e-8);
  // Peak at the midpoint: dy * pi / (2 T) = 2 pi / 8.
  EXPECT_DOUBLE_EQ(trajectory.velocity(2), kPi / 4);
  for (double t = 0.05; t < 4; t += 0.37) {
    double h = 1e-6;
    double numeric = (trajectory.position(t + h) - trajectory.position(t - h)) / (2 * h);
    EXPECT_NEAR(trajectory.velocity(t), numeric, 1e-7) << t;
  }
  // Mean speed = |dy| / T.
  EXPECT_DOUBLE_EQ(trajectory.position(4) - trajectory.position(0), 2.0);
}

TEST(HalfCosine, RejectsUnorderedCommands) {
  EXPECT_THROW(HalfCosineTrajectory({{0, 0, 1}}, 0), std::invalid_argument);
  EXPECT_THROW(HalfCosineTrajectory({{0, 2, 1}, {1, 3, 0}}, 0), std::invalid_argument);
  EXPECT_THROW(HalfCosineTrajectory({{0, NAN, 1}}, 0), std::invalid_argument);
  EXPECT_NO_THROW(HalfCosineTrajectory({}, 0));
  EXPECT_EQ(HalfCosineTrajectory({}, 0.5).position(3), 0.5);
}

TEST(Quantize, GivesCleanMultiples) {
  EXPECT_EQ(quantizeTime(0.1 + 0.2), 0.3);
  EXPECT_EQ(quantizeTime(12.34), 12.3);
  EXPECT_EQ(quantizeTime(7.0, 0.25), 7.0);
  EXPECT_EQ(quantizeTime(7.1, 0.25), 7.0);
}

TEST(MoveAtSpeed, DurationFromSpeedRoundedUpWithAMinimum) {
  EXPECT_EQ(moveAtSpeed(1.0, 0.0, 1.0, 0.4, 1.0), (MoveCommand{1.0, 3.5, 1.0}));
  EXPECT_EQ(moveAtSpeed(1.0, 0.0, 1.0, 0.3, 1.0), (MoveCommand{1.0, 4.4, 1.0}));  // 3.33 -> 3.4
  EXPECT_EQ(moveAtSpeed(0.0, 0.0, 0.1, 0.4, 1.0), (MoveCommand{0.0, 1.0, 0.1}));  // minimum
  EXPECT_THROW(moveAtSpeed(0, 0, 1, 0, 1), std::invalid_argument);
}

ObstacleConfig mode(const std::string& name, std::uint64_t seed = 1) {
  ObstacleConfig config;
  config.mode = name;
  config.seed = seed;
  return config;
}

// Structural checks every generated trajectory must pass.
void expectWellFormed(const std::vector<MoveCommand>& commands, double tBegin, double tEnd,
                      double yStart) {
  ASSERT_FALSE(commands.empty());
  EXPECT_GE(commands.front().tStart, tBegin - 1e-12);
  EXPECT_GE(commands.back().tEnd, tEnd);
  HalfCosineTrajectory trajectory(commands, yStart);  // throws if unordered
  for (size_t i = 0; i < commands.size(); ++i) {
    EXPECT_TRUE(onGrid(commands[i].tStart)) << i << " " << commands[i].tStart;
    EXPECT_TRUE(onGrid(commands[i].tEnd)) << i << " " << commands[i].tEnd;
    EXPECT_GE(commands[i].yTarget, -1.0);
    EXPECT_LE(commands[i].yTarget, 1.0);
  }
  for (double t = tBegin; t <= commands.back().tEnd; t += 0.05) {
    double y = trajectory.position(t);
    ASSERT_GE(y, -1.0) << t;
    ASSERT_LE(y, 1.0) << t;
  }
}

TEST(ObstacleTrajectory, RandomIsAContiguousChainWithinTheConfiguredRanges) {
  ObstacleConfig config = mode("random", 42);
  auto commands = obstacleTrajectory(config, 0, 500, 0.0);
  expectWellFormed(commands, 0, 500, 0.0);
  EXPECT_GT(commands.size(), 50u);
  double previous = 0.0;
  for (size_t i = 0; i < commands.size(); ++i) {
    const MoveCommand& c = commands[i];
    if (i > 0) {
      EXPECT_EQ(c.tStart, commands[i - 1].tEnd) << i;  // no gaps
    }
    double duration = c.tEnd - c.tStart;
    double dy = std::fabs(c.yTarget - previous);
    EXPECT_GE(duration, config.minMoveTime - 1e-12);
    // Rounded up to 0.1: never faster than 0.4, at most 0.1 longer than |dy| / 0.2.
    EXPECT_LE(dy / duration, config.speedRange[1] + 1e-12) << i;
    EXPECT_LE(duration, std::max(dy / config.speedRange[0], config.minMoveTime) + 0.1 + 1e-9);
    previous = c.yTarget;
  }
  EXPECT_EQ(commands.front().tStart, 0.0);
}

TEST(ObstacleTrajectory, RandomHonoursYRangeAndStartsOnTheGrid) {
  ObstacleConfig config = mode("random", 3);
  config.yRange = {0.25, 0.75};
  auto commands = obstacleTrajectory(config, 10.04, 100, 0.0);
  expectWellFormed(commands, 10.04, 100, 0.0);
  EXPECT_EQ(commands.front().tStart, 10.1);
  for (const MoveCommand& c : commands) {
    EXPECT_GE(c.yTarget, 0.25);
    EXPECT_LT(c.yTarget, 0.75);
  }
}

TEST(ObstacleTrajectory, SeedsReproduceAndDiffer) {
  auto a = obstacleTrajectory(mode("random", 7), 0, 200, 0);
  auto b = obstacleTrajectory(mode("random", 7), 0, 200, 0);
  auto c = obstacleTrajectory(mode("random", 8), 0, 200, 0);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  // A shorter run is a prefix of a longer one (data sets can be extended).
  auto shorter = obstacleTrajectory(mode("random", 7), 0, 50, 0);
  ASSERT_LE(shorter.size(), a.size());
  EXPECT_TRUE(std::equal(shorter.begin(), shorter.end(), a.begin()));
  // The recipe is pinned: changing it silently would change every data set. (First draw of
  // mt19937_64 seeded with 1 is 2469588189546311528; its top 53 bits / 2^53 = 0.13387664...)
  double u = double(2469588189546311528ull >> 11) * 0x1.0p-53;
  EXPECT_DOUBLE_EQ(obstacleTrajectory(mode("random", 1), 0, 1, 0)[0].yTarget, -1.0 + 2.0 * u);
}

TEST(ObstacleTrajectory, IntermittentPausesEqualThePause) {
  ObstacleConfig config = mode("intermittent", 5);
  auto commands = obstacleTrajectory(config, 0, 300, 0.0);
  expectWellFormed(commands, 0, 300, 0.0);
  ASSERT_GT(commands.size(), 10u);
  HalfCosineTrajectory trajectory(commands, 0.0);
  for (size_t i = 1; i < commands.size(); ++i) {
    EXPECT_NEAR(commands[i].tStart - commands[i - 1].tEnd, 5.0, 1e-9) << i;
    // The body holds still for the whole pause.
    for (double t = commands[i - 1].tEnd; t <= commands[i].tStart; t += 0.5) {
      EXPECT_EQ(trajectory.position(t), commands[i - 1].yTarget);
    }
  }
  // Same draws as random: the moves' targets are those of the random chain with the same seed.
  auto random = obstacleTrajectory(mode("random", 5), 0, 300, 0.0);
  EXPECT_EQ(commands[3].yTarget, random[3].yTarget);
}

TEST(ObstacleTrajectory, SinusoidIsTheOneSidedSine) {
  ObstacleConfig config = mode("sinusoid");
  auto commands = obstacleTrajectory(config, 0, 100, 0.0);
  expectWellFormed(commands, 0, 100, 0.0);
  ASSERT_EQ(commands.size(), 10u);
  for (const MoveCommand& c : commands) EXPECT_EQ(c.tEnd - c.tStart, 10.0);
  HalfCosineTrajectory trajectory(commands, 0.0);
  double T = 20;
  double maxError = 0;
  for (double t = 0; t <= 100; t += 0.01) {
    double y = trajectory.position(t);
    EXPECT_GE(y, 0.0);
    EXPECT_LE(y, 1.0);
    maxError = std::max(maxError, std::fabs(y - (0.5 + 0.5 * std::sin(2 * kPi * (t - T / 4) / T))));
  }
  EXPECT_LT(maxError, 1e-12);
  // Starting above the mean, the first move goes down to the farther extreme.
  auto fromTop = obstacleTrajectory(config, 0, 40, 0.9);
  EXPECT_EQ(fromTop[0].yTarget, 0.0);
  EXPECT_EQ(fromTop[1].yTarget, 1.0);
}

TEST(ObstacleTrajectory, FixedHoldsOrMovesOnce) {
  ObstacleConfig config = mode("fixed");
  EXPECT_EQ(obstacleTrajectory(config, 0, 20, 0.0), (std::vector<MoveCommand>{{0, 20, 0}}));
  config.y = 0.5;
  auto commands = obstacleTrajectory(config, 0, 20, 0.0);
  ASSERT_EQ(commands.size(), 2u);
  EXPECT_EQ(commands[0], (MoveCommand{0, 2.5, 0.5}));  // 0.5 at speedRange[0] = 0.2
  EXPECT_EQ(commands[1], (MoveCommand{2.5, 20, 0.5}));
}

TEST(ObstacleTrajectory, RejectsBadArguments) {
  EXPECT_THROW(obstacleTrajectory(mode("random"), 5, 5, 0), std::invalid_argument);
  EXPECT_THROW(obstacleTrajectory(mode("random"), 0, 5, 1.5), std::invalid_argument);
  EXPECT_THROW(obstacleTrajectory(mode("zigzag"), 0, 5, 0), std::invalid_argument);
  EXPECT_THROW(obstacleTrajectory(mode("random"), 0, 5, 0, 0.0), std::invalid_argument);
}

TEST(StartupKick, UpAndBackWithinBounds) {
  StartupKickConfig kick;  // start 0, amplitude 0.3, duration 6
  EXPECT_EQ(startupKickMoves(kick, 0.0), (std::vector<MoveCommand>{{0, 3, 0.3}, {3, 6, 0.0}}));
  EXPECT_EQ(startupKickMoves(kick, 0.9),  // +y would leave [-1, 1]: bump downwards
            (std::vector<MoveCommand>{{0, 3, 0.9 - 0.3}, {3, 6, 0.9}}));
  kick.enabled = false;
  EXPECT_TRUE(startupKickMoves(kick, 0.0).empty());
}

TEST(StartupKick, CaseCommandsComposeKickAndHold) {
  CaseConfig config;  // fixed obstacle at 0, kick enabled, endTime 20
  auto commands = obstacleCommandsForCase(config, 0, 20, 0.0);
  EXPECT_EQ(commands, (std::vector<MoveCommand>{{0, 3, 0.3}, {3, 6, 0}, {6, 20, 0}}));
  HalfCosineTrajectory trajectory(commands, 0.0);
  EXPECT_DOUBLE_EQ(trajectory.position(3), 0.3);
  EXPECT_EQ(trajectory.position(6), 0.0);
  // A resumed run after the kick does not repeat it.
  EXPECT_EQ(obstacleCommandsForCase(config, 10, 20, 0.0), (std::vector<MoveCommand>{{10, 20, 0}}));
  config.obstacle.mode = "sinusoid";
  EXPECT_EQ(obstacleCommandsForCase(config, 0, 20, 0.0),
            obstacleTrajectory(config.obstacle, 0, 20, 0.0));
}

}  // namespace
}  // namespace perceptfoam
