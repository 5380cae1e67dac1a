/*---------------------------------------------------------------------------*\
    PerceptFoam: commanded solid-body motion in one direction.

Class
    Foam::solidBodyMotionFunctions::commandedMotion

Description
    Moves a cell zone along `axis` through a chain of commanded moves read from a
    text file that another program (the PerceptFoam driver) appends to while the
    solver runs. Each command is a move to a target position between a start and
    an end time, with a half-cosine profile (zero velocity at both ends):

        y(t) = y0 + (yTarget - y0) (1 - cos(pi s)) / 2,  s = (t - tStart)/(tEnd - tStart)

    Between moves and after the last one the body holds its position. The file
    format is documented in docs/formats.md:

        # seq tStart tEnd yTarget
        0   0.0    2.0  0.5

    With `waitForCommands true` the solver never steps past the last commanded
    time: it re-reads the file until a command covers the new time step, and
    stops with a fatal error after `commandTimeout` wall seconds. That is what
    lets a learner choose the next move from the samples of the last one
    without restarting the solver.

    In parallel the master reads the file and scatters the commands, so every
    rank moves the mesh identically even while the file is being appended to.

Usage
    \verbatim
    agentZone
    {
        solidBodyMotionFunction commandedMotion;
        commandFile     "<case>/commands/agent.txt";
        axis            (0 1 0);
        y0              0;          // position before the first command
        yMin            -1;         // allowed range of targets
        yMax            1;
        waitForCommands true;       // block at the end of the commanded horizon
        commandTimeout  600;        // wall seconds to wait for a command
        pollInterval    0.005;      // wall seconds between re-reads while waiting
    }
    \endverbatim

\*---------------------------------------------------------------------------*/

#ifndef commandedMotion_H
#define commandedMotion_H

#include "DynamicList.H"
#include "solidBodyMotionFunction.H"

namespace Foam {
namespace solidBodyMotionFunctions {

class commandedMotion : public solidBodyMotionFunction {
 public:
  //- One line of the command file
  struct moveCommand {
    scalar tStart;
    scalar tEnd;
    scalar yTarget;
  };

 private:
  // Settings (from the dictionary)
  fileName commandFile_;
  vector axis_;
  scalar y0_;
  scalar yMin_;
  scalar yMax_;
  bool waitForCommands_;
  scalar commandTimeout_;
  scalar pollInterval_;

  // State. transformation() is const in the base class; the commands are a
  // cache of the file, so they are mutable.
  mutable DynamicList<moveCommand> commands_;
  mutable double fileModTime_;

  //- Parse the whole file (master only). Returns false if it does not exist.
  //  A malformed or inconsistent line is a fatal error naming file and line.
  bool parseFile(DynamicList<moveCommand>& commands) const;

  //- Re-read the file if it changed, and (when waiting is on) block until a
  //  command covers time t. Collective: all ranks must call it.
  void updateCommands(scalar t) const;

  //- The last commanded time (-GREAT without commands)
  scalar horizon() const;

  commandedMotion(const commandedMotion&) = delete;
  void operator=(const commandedMotion&) = delete;

 public:
  TypeName("commandedMotion");

  commandedMotion(const dictionary& SBMFCoeffs, const Time& runTime);

  virtual autoPtr<solidBodyMotionFunction> clone() const {
    return autoPtr<solidBodyMotionFunction>(new commandedMotion(SBMFCoeffs_, time_));
  }

  virtual ~commandedMotion() = default;

  //- Position along the axis at time t from the commands read so far
  scalar position(scalar t) const;

  virtual septernion transformation() const;

  virtual bool read(const dictionary& SBMFCoeffs);
};

}  // namespace solidBodyMotionFunctions
}  // namespace Foam

#endif
