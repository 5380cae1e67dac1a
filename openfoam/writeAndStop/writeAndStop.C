/*---------------------------------------------------------------------------*\
    PerceptFoam: write the fields at a requested time and end the run.
    See writeAndStop.H.
\*---------------------------------------------------------------------------*/

#include "IFstream.H"
#include "OSspecific.H"
#include "Pstream.H"
#include "Time.H"
#include "addToRunTimeSelectionTable.H"
#include "writeAndStop.H"

namespace Foam {
namespace functionObjects {
defineTypeNameAndDebug(writeAndStop, 0);
addToRunTimeSelectionTable(functionObject, writeAndStop, dictionary);
}  // namespace functionObjects
}  // namespace Foam

Foam::functionObjects::writeAndStop::writeAndStop(const word& name, const Time& runTime,
                                                  const dictionary& dict)
    : functionObject(name),
      time_(runTime),
      file_(),
      hasRequest_(false),
      stopTime_(0),
      fileModified_(-1) {
  read(dict);
}

bool Foam::functionObjects::writeAndStop::read(const dictionary& dict) {
  functionObject::read(dict);
  file_ = dict.get<fileName>("file");
  file_.expand();
  if (!file_.isAbsolute()) file_ = time_.globalPath() / file_;
  fileModified_ = -1;
  hasRequest_ = false;
  return true;
}

void Foam::functionObjects::writeAndStop::readRequest() {
  label changed = 0;
  scalar stopTime = 0;
  label valid = 0;
  if (Pstream::master()) {
    const double modified = isFile(file_) ? highResLastModified(file_) : -1;
    if (modified != fileModified_) {
      changed = 1;
      fileModified_ = modified;
      if (modified >= 0) {
        IFstream is(file_);
        token t(is);
        if (t.isNumber()) {
          stopTime = t.number();
          valid = 1;
        } else if (t.good()) {
          FatalErrorInFunction << file_ << ": expected one number, the stop time, found " << t
                               << exit(FatalError);
        }
      }
    }
  }
  Pstream::scatter(changed);
  if (!changed) return;
  Pstream::scatter(stopTime);
  Pstream::scatter(valid);
  hasRequest_ = valid;
  stopTime_ = stopTime;
}

bool Foam::functionObjects::writeAndStop::execute() {
  readRequest();
  if (!hasRequest_) return true;
  const scalar t = time_.value();
  const scalar halfStep = 0.5 * time_.deltaTValue();
  if (mag(t - stopTime_) < halfStep) {
    Info << type() << ": requested stop at t = " << stopTime_ << ": writing and ending the run"
         << endl;
    hasRequest_ = false;
    const_cast<Time&>(time_).writeAndEnd();
  }
  return true;
}

bool Foam::functionObjects::writeAndStop::write() { return true; }
