/*---------------------------------------------------------------------------*\
    PerceptFoam: write the fields at a requested time and end the run.

Class
    Foam::functionObjects::writeAndStop

Description
    Lets a coupled driver make the solver's state durable at a time it chooses
    while the run is under way (the end of an RL episode, say). The driver
    writes one number, the stop time T, into `file`; when the solver has
    finished the time step that reaches T (|t - T| < deltaT/2), this function
    object writes every field at t and ends the run cleanly (Time::writeAndEnd).
    A later start of the solver continues from that time folder.

    OpenFOAM's own `abort` function object cannot do this: it acts on the time
    step after it sees its file, and the driver cannot create the file at the
    right step because the solver of a coupled case is blocked waiting for the
    next command. Here the stop time is written before the command that
    reaches it, so the request is always seen in time.

    A request for a time already past (a stale file left from before a
    restart) is ignored. The file is re-read whenever its modification time
    changes; a missing or empty file means no request.

Usage
    \verbatim
    episodeStop
    {
        type            writeAndStop;
        libs            ("libperceptFoam.so");
        file            "commands/stop.txt";   // relative to the case
    }
    \endverbatim

\*---------------------------------------------------------------------------*/

#ifndef writeAndStop_H
#define writeAndStop_H

#include "fileName.H"
#include "functionObject.H"

namespace Foam {

class Time;

namespace functionObjects {

class writeAndStop : public functionObject {
  const Time& time_;
  fileName file_;
  // The request read from file_: stop time, valid only when hasRequest_.
  bool hasRequest_;
  scalar stopTime_;
  double fileModified_;

  //- Re-reads file_ when it changed (master reads, all ranks agree).
  void readRequest();

 public:
  TypeName("writeAndStop");

  writeAndStop(const word& name, const Time& runTime, const dictionary& dict);

  virtual ~writeAndStop() = default;

  virtual bool read(const dictionary& dict);
  virtual bool execute();
  virtual bool write();
};

}  // namespace functionObjects
}  // namespace Foam

#endif
