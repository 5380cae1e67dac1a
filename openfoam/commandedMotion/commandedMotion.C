/*---------------------------------------------------------------------------*\
    PerceptFoam: commanded solid-body motion in one direction.
    See commandedMotion.H and docs/formats.md.
\*---------------------------------------------------------------------------*/

#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "IStringStream.H"
#include "OSspecific.H"
#include "Pstream.H"
#include "addToRunTimeSelectionTable.H"
#include "commandedMotion.H"
#include "mathematicalConstants.H"
#include "septernion.H"

namespace Foam {
namespace solidBodyMotionFunctions {
defineTypeNameAndDebug(commandedMotion, 0);
addToRunTimeSelectionTable(solidBodyMotionFunction, commandedMotion, dictionary);
}  // namespace solidBodyMotionFunctions
}  // namespace Foam

namespace {
// Times within this of the horizon count as covered: the solver's time is a
// sum of time steps and carries round-off.
Foam::scalar timeTolerance(Foam::scalar t) {
  return 1e-8 * Foam::max(Foam::scalar(1), Foam::mag(t));
}
}  // namespace

Foam::solidBodyMotionFunctions::commandedMotion::commandedMotion(const dictionary& SBMFCoeffs,
                                                                 const Time& runTime)
    : solidBodyMotionFunction(SBMFCoeffs, runTime), fileModTime_(-1) {
  read(SBMFCoeffs);
}

bool Foam::solidBodyMotionFunctions::commandedMotion::read(const dictionary& SBMFCoeffs) {
  solidBodyMotionFunction::read(SBMFCoeffs);

  commandFile_ = SBMFCoeffs_.get<fileName>("commandFile");
  commandFile_.expand();
  axis_ = SBMFCoeffs_.getOrDefault<vector>("axis", vector(0, 1, 0));
  if (mag(axis_) < SMALL) {
    FatalIOErrorInFunction(SBMFCoeffs_) << "axis must be non-zero" << exit(FatalIOError);
  }
  axis_ /= mag(axis_);
  y0_ = SBMFCoeffs_.getOrDefault<scalar>("y0", 0);
  yMin_ = SBMFCoeffs_.getOrDefault<scalar>("yMin", -1);
  yMax_ = SBMFCoeffs_.getOrDefault<scalar>("yMax", 1);
  waitForCommands_ = SBMFCoeffs_.getOrDefault<bool>("waitForCommands", false);
  commandTimeout_ = SBMFCoeffs_.getOrDefault<scalar>("commandTimeout", 600);
  pollInterval_ = SBMFCoeffs_.getOrDefault<scalar>("pollInterval", 0.005);
  if (!(yMin_ < yMax_) || y0_ < yMin_ || y0_ > yMax_ || commandTimeout_ <= 0 ||
      pollInterval_ <= 0) {
    FatalIOErrorInFunction(SBMFCoeffs_)
        << "need yMin < yMax, y0 in [yMin, yMax], commandTimeout > 0 and pollInterval > 0; got"
        << " yMin " << yMin_ << " yMax " << yMax_ << " y0 " << y0_ << " commandTimeout "
        << commandTimeout_ << " pollInterval " << pollInterval_ << exit(FatalIOError);
  }

  commands_.clear();
  fileModTime_ = -1;
  updateCommands(time_.value());
  Info << "commandedMotion: " << commands_.size() << " commands from " << commandFile_.c_str()
       << " (horizon " << horizon() << (waitForCommands_ ? ", waiting for more" : "") << ")"
       << endl;
  return true;
}

bool Foam::solidBodyMotionFunctions::commandedMotion::parseFile(
    DynamicList<moveCommand>& commands) const {
  std::ifstream in(commandFile_.c_str(), std::ios::binary);
  if (!in.good()) {
    return false;
  }
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();

  commands.clear();
  std::size_t lineStart = 0;
  label lineNo = 0;
  while (lineStart < text.size()) {
    const std::size_t lineEnd = text.find('\n', lineStart);
    if (lineEnd == std::string::npos) {
      break;  // an unterminated last line is still being written
    }
    ++lineNo;
    const std::string line = text.substr(lineStart, lineEnd - lineStart);
    lineStart = lineEnd + 1;

    const std::size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') {
      continue;
    }

    std::istringstream fields(line);
    long seq;
    moveCommand cmd;
    std::string extra;
    const bool parsed = static_cast<bool>(fields >> seq >> cmd.tStart >> cmd.tEnd >> cmd.yTarget);
    const char* problem = nullptr;
    if (!parsed || (fields >> extra)) {
      problem = "expected exactly 'seq tStart tEnd yTarget'";
    } else if (seq != commands.size()) {
      problem = "seq must count 0, 1, 2, ... without gaps";
    } else if (!(cmd.tEnd > cmd.tStart)) {
      problem = "tEnd must be greater than tStart (mean speed must be positive)";
    } else if (commands.size() && cmd.tStart < commands.last().tEnd - timeTolerance(cmd.tStart)) {
      problem = "tStart must not be before the previous command's tEnd";
    } else if (cmd.yTarget < yMin_ || cmd.yTarget > yMax_) {
      problem = "yTarget out of the allowed range [yMin, yMax]";
    }
    if (problem) {
      FatalErrorInFunction << commandFile_.c_str() << ":" << lineNo << ": " << problem << " (yMin "
                           << yMin_ << ", yMax " << yMax_ << "): '" << line.c_str() << "'"
                           << exit(FatalError);
    }
    commands.append(cmd);
  }
  return true;
}

void Foam::solidBodyMotionFunctions::commandedMotion::updateCommands(scalar t) const {
  using clock = std::chrono::steady_clock;
  const auto waitStart = clock::now();
  bool announced = false;

  while (true) {
    // The master reads; everyone receives the same list.
    label state = 0;  // 0 covered/not waiting, 1 keep waiting, 2 timed out
    List<scalar> flat;
    if (Pstream::master()) {
      // While waiting, read the file on every poll, not only when its time stamp changes: the
      // kernel stamps a file when a write begins, so a read during the driver's append can see
      // the new stamp but not yet the new line, and that line would then never be read (a
      // deadlock: solver and driver each waiting for the other; seen once in ~1,000 RL moves).
      const double modTime = highResLastModified(commandFile_);
      if (modTime != fileModTime_ || announced) {
        DynamicList<moveCommand> fresh;
        const bool exists = parseFile(fresh);
        if (!exists && !waitForCommands_) {
          FatalErrorInFunction << "command file " << commandFile_.c_str() << " does not exist"
                               << exit(FatalError);
        }
        commands_ = fresh;
        fileModTime_ = modTime;
      }
      if (waitForCommands_ && t > horizon() + timeTolerance(t)) {
        const double waited = std::chrono::duration<double>(clock::now() - waitStart).count();
        state = waited > commandTimeout_ ? 2 : 1;
      }
      flat.setSize(3 * commands_.size());
      forAll(commands_, i) {
        flat[3 * i] = commands_[i].tStart;
        flat[3 * i + 1] = commands_[i].tEnd;
        flat[3 * i + 2] = commands_[i].yTarget;
      }
    }
    Pstream::scatter(state);
    if (state == 2) {
      FatalErrorInFunction << "no command covers t = " << t << " in " << commandFile_.c_str()
                           << " after waiting " << commandTimeout_
                           << " wall seconds (commandTimeout); last commanded time " << horizon()
                           << exit(FatalError);
    }
    if (state == 1) {
      if (!announced) {
        Info << "commandedMotion: waiting for a command covering t = " << t << " in "
             << commandFile_.c_str() << " (horizon " << horizon() << ")" << endl;
        announced = true;
      }
      if (Pstream::master()) {
        std::this_thread::sleep_for(std::chrono::duration<double>(pollInterval_));
      }
      continue;
    }
    Pstream::scatter(flat);
    if (!Pstream::master()) {
      commands_.setSize(flat.size() / 3);
      forAll(commands_, i) {
        commands_[i] = moveCommand{flat[3 * i], flat[3 * i + 1], flat[3 * i + 2]};
      }
    }
    return;
  }
}

Foam::scalar Foam::solidBodyMotionFunctions::commandedMotion::horizon() const {
  return commands_.size() ? commands_.last().tEnd : -GREAT;
}

Foam::scalar Foam::solidBodyMotionFunctions::commandedMotion::position(scalar t) const {
  scalar y = y0_;
  for (const moveCommand& cmd : commands_) {
    if (t <= cmd.tStart) {
      break;
    }
    if (t >= cmd.tEnd) {
      y = cmd.yTarget;
      continue;
    }
    const scalar s = (t - cmd.tStart) / (cmd.tEnd - cmd.tStart);
    return y + (cmd.yTarget - y) * 0.5 * (1 - std::cos(constant::mathematical::pi * s));
  }
  return y;
}

Foam::septernion Foam::solidBodyMotionFunctions::commandedMotion::transformation() const {
  const scalar t = time_.value();
  updateCommands(t);
  const vector displacement = axis_ * position(t);
  // Same convention as the built-in linearMotion: translate by -displacement.
  return septernion(-displacement) * quaternion(1);
}
