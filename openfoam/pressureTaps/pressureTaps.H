/*---------------------------------------------------------------------------*\
    PerceptFoam: surface-pressure taps and force coefficients of two cylinders.

Class
    Foam::functionObjects::pressureTaps

Description
    Samples the kinematic pressure on a cylinder wall patch (the agent) at
    nTaps points evenly spaced round its circumference, at exact multiples of
    `interval` in time, and records with each sample the centre y of the agent
    and of a second cylinder (the obstacle) and the drag and lift coefficients
    of both (pressure plus viscous force, per unit span).

    Tap i sits at angle theta_i = 2 pi i / nTaps, measured from the upstream
    stagnation point (the point facing -flowDir) counter-clockwise about
    +z. The taps ride with the cylinder: angles are taken about the patch
    centroid at the sample time. The pressure at a tap is interpolated linearly
    in angle between the two wall faces whose centres bracket it.

    The time step must divide `interval` (checked), so every sample lies on a
    solver time step and no time interpolation is needed.

    Output: postProcessing/<name>/<startTime>/samples.dat, one line per sample,
    flushed after every line (format in docs/formats.md). Works in parallel: the
    wall values are gathered to the master, which writes.

Usage
    \verbatim
    agentTaps
    {
        type            pressureTaps;
        libs            ("libperceptFoam.so");
        agentPatch      agent;
        obstaclePatch   obstacle;    // optional; none (or absent): no second cylinder
        nTaps           200;
        interval        0.1;
        magUInf         1;
        diameter        1;
        flowDir         (1 0 0);     // drag direction; lift is z x flowDir
        p               p;           // optional field names
        U               U;
    }
    \endverbatim

\*---------------------------------------------------------------------------*/

#ifndef pressureTaps_H
#define pressureTaps_H

#include "OFstream.H"
#include "autoPtr.H"
#include "fvMeshFunctionObject.H"
#include "scalarField.H"
#include "vectorField.H"
#include "volFields.H"

namespace Foam {
namespace functionObjects {

class pressureTaps : public fvMeshFunctionObject {
  //- Forces and centre of one cylinder wall patch
  struct cylinderState {
    vector centre;
    vector force;
  };

  // Settings
  word agentPatchName_;
  word obstaclePatchName_;  // empty when there is none
  label nTaps_;
  scalar interval_;
  scalar magUInf_;
  scalar diameter_;
  vector flowDir_;
  vector liftDir_;
  word pName_;
  word UName_;

  // State
  label lastSampleIndex_;
  autoPtr<OFstream> output_;

  //- Patch index by name, fatal if missing or not a wall of the mesh
  label patchIndex(const word& name) const;

  //- Area-weighted centre and pressure + viscous force of a patch (collective)
  cylinderState cylinder(label patchi, const volTensorField& gradU) const;

  //- Pressure at the taps of the agent (collective; meaningful on master)
  scalarField tapPressures(label patchi, const vector& centre) const;

  //- Open the output file for this run's start time and write its header
  void openOutput();

  pressureTaps(const pressureTaps&) = delete;
  void operator=(const pressureTaps&) = delete;

 public:
  TypeName("pressureTaps");

  pressureTaps(const word& name, const Time& runTime, const dictionary& dict);

  virtual ~pressureTaps() = default;

  virtual bool read(const dictionary& dict);

  //- Take a sample when the time is a multiple of the interval
  virtual bool execute();

  //- Samples are written in execute(); nothing to do here
  virtual bool write();
};

}  // namespace functionObjects
}  // namespace Foam

#endif
