/*---------------------------------------------------------------------------*\
    PerceptFoam: surface-pressure taps and force coefficients of two cylinders.
    See pressureTaps.H and docs/formats.md.
\*---------------------------------------------------------------------------*/

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include "ListListOps.H"
#include "addToRunTimeSelectionTable.H"
#include "fvcGrad.H"
#include "mathematicalConstants.H"
#include "pressureTaps.H"
#include "surfaceFields.H"
#include "volFields.H"
#include "wallPolyPatch.H"

namespace Foam {
namespace functionObjects {
defineTypeNameAndDebug(pressureTaps, 0);
addToRunTimeSelectionTable(functionObject, pressureTaps, dictionary);
}  // namespace functionObjects
}  // namespace Foam

Foam::functionObjects::pressureTaps::pressureTaps(const word& name, const Time& runTime,
                                                  const dictionary& dict)
    : fvMeshFunctionObject(name, runTime, dict), lastSampleIndex_(-1) {
  read(dict);
}

bool Foam::functionObjects::pressureTaps::read(const dictionary& dict) {
  fvMeshFunctionObject::read(dict);

  agentPatchName_ = dict.get<word>("agentPatch");
  obstaclePatchName_ = dict.getOrDefault<word>("obstaclePatch", word::null);
  if (obstaclePatchName_ == "none") obstaclePatchName_.clear();  // single-cylinder case
  nTaps_ = dict.getOrDefault<label>("nTaps", 200);
  interval_ = dict.getOrDefault<scalar>("interval", 0.1);
  magUInf_ = dict.getOrDefault<scalar>("magUInf", 1);
  diameter_ = dict.getOrDefault<scalar>("diameter", 1);
  flowDir_ = dict.getOrDefault<vector>("flowDir", vector(1, 0, 0));
  pName_ = dict.getOrDefault<word>("p", "p");
  UName_ = dict.getOrDefault<word>("U", "U");

  if (nTaps_ < 1 || interval_ <= 0 || magUInf_ <= 0 || diameter_ <= 0 || mag(flowDir_) < SMALL) {
    FatalIOErrorInFunction(dict)
        << "need nTaps >= 1, interval > 0, magUInf > 0, diameter > 0, flowDir non-zero"
        << exit(FatalIOError);
  }
  flowDir_ /= mag(flowDir_);
  liftDir_ = vector(0, 0, 1) ^ flowDir_;

  // A sample must fall on a time step: the step has to divide the interval.
  const scalar stepsPerSample = interval_ / time_.deltaTValue();
  if (time_.controlDict().getOrDefault<bool>("adjustTimeStep", false) ||
      mag(stepsPerSample - std::round(stepsPerSample)) > 1e-6 * stepsPerSample) {
    FatalIOErrorInFunction(dict) << "pressureTaps needs a fixed deltaT that divides interval "
                                 << interval_ << " (deltaT = interval/k, k integer); got deltaT "
                                 << time_.deltaTValue()
                                 << (time_.controlDict().getOrDefault<bool>("adjustTimeStep", false)
                                         ? " with adjustTimeStep on"
                                         : "")
                                 << exit(FatalIOError);
  }

  patchIndex(agentPatchName_);
  if (!obstaclePatchName_.empty()) {
    patchIndex(obstaclePatchName_);
  }
  Info << type() << " " << name() << ": " << nTaps_ << " taps on patch " << agentPatchName_
       << " every " << interval_ << " time units" << endl;
  return true;
}

Foam::label Foam::functionObjects::pressureTaps::patchIndex(const word& name) const {
  const label patchi = mesh_.boundaryMesh().findPatchID(name);
  if (patchi < 0 || !isA<wallPolyPatch>(mesh_.boundaryMesh()[patchi])) {
    FatalErrorInFunction << "pressureTaps " << this->name() << ": no wall patch named " << name
                         << "; wall patches are "
                         << mesh_.boundaryMesh().findPatchIDs<wallPolyPatch>() << exit(FatalError);
  }
  return patchi;
}

Foam::functionObjects::pressureTaps::cylinderState Foam::functionObjects::pressureTaps::cylinder(
    label patchi, const volTensorField& gradU) const {
  const volScalarField& p = lookupObject<volScalarField>(pName_);
  const dictionary& transport = lookupObject<dictionary>("transportProperties");
  const dimensionedScalar nu("nu", dimViscosity, transport);

  const vectorField& Sf = mesh_.Sf().boundaryField()[patchi];
  const scalarField& magSf = mesh_.magSf().boundaryField()[patchi];
  const vectorField& Cf = mesh_.Cf().boundaryField()[patchi];

  // Wall shear from the velocity gradient's boundary value, as OpenFOAM's
  // forces function object does for a laminar incompressible flow.
  const symmTensorField devReff(-nu.value() * dev(twoSymm(gradU.boundaryField()[patchi])));

  // Sf points out of the fluid, into the cylinder: p Sf is the pressure force on it.
  vector force = sum(Sf * p.boundaryField()[patchi]) + sum(Sf & devReff);
  vector weightedCentre = sum(Cf * magSf);
  scalar area = sum(magSf);
  reduce(force, sumOp<vector>());
  reduce(weightedCentre, sumOp<vector>());
  reduce(area, sumOp<scalar>());
  return cylinderState{weightedCentre / area, force};
}

Foam::scalarField Foam::functionObjects::pressureTaps::tapPressures(label patchi,
                                                                    const vector& centre) const {
  const volScalarField& p = lookupObject<volScalarField>(pName_);
  const vectorField& Cf = mesh_.Cf().boundaryField()[patchi];

  // Angle of each wall face from the upstream stagnation direction -flowDir,
  // counter-clockwise about +z.
  const vector upstream = -flowDir_;
  const vector ccwNormal = vector(0, 0, 1) ^ upstream;
  scalarField angle(Cf.size());
  forAll(Cf, facei) {
    const vector r = Cf[facei] - centre;
    scalar theta = std::atan2(r & ccwNormal, r & upstream);
    if (theta < 0) theta += constant::mathematical::twoPi;
    angle[facei] = theta;
  }

  List<scalarField> allAngles(Pstream::nProcs());
  List<scalarField> allP(Pstream::nProcs());
  allAngles[Pstream::myProcNo()] = angle;
  allP[Pstream::myProcNo()] = p.boundaryField()[patchi];
  Pstream::gatherList(allAngles);
  Pstream::gatherList(allP);

  scalarField taps(nTaps_, std::numeric_limits<scalar>::quiet_NaN());
  if (!Pstream::master()) {
    return taps;
  }
  const scalarField faceAngle =
      ListListOps::combine<scalarField>(allAngles, accessOp<scalarField>());
  const scalarField faceP = ListListOps::combine<scalarField>(allP, accessOp<scalarField>());
  const label nFaces = faceAngle.size();

  std::vector<label> order(nFaces);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](label a, label b) { return faceAngle[a] < faceAngle[b]; });

  // Walk the taps and the sorted faces together; the face list wraps round
  // at 2 pi, so the bracket of a tap before the first face is (last, first).
  label upper = 0;
  for (label i = 0; i < nTaps_; ++i) {
    const scalar theta = constant::mathematical::twoPi * i / nTaps_;
    while (upper < nFaces && faceAngle[order[upper]] < theta) ++upper;
    const label hi = order[upper % nFaces];
    const label lo = order[(upper + nFaces - 1) % nFaces];
    scalar span = faceAngle[hi] - faceAngle[lo];
    scalar offset = theta - faceAngle[lo];
    if (span <= 0) span += constant::mathematical::twoPi;
    if (offset < 0) offset += constant::mathematical::twoPi;
    const scalar w = span > 0 ? offset / span : 0;
    taps[i] = (1 - w) * faceP[lo] + w * faceP[hi];
  }
  return taps;
}

void Foam::functionObjects::pressureTaps::openOutput() {
  if (!Pstream::master()) return;
  const fileName dir =
      time_.globalPath() / "postProcessing" / name() / time_.timeName(time_.startTime().value());
  mkDir(dir);
  output_.reset(new OFstream(dir / "samples.dat"));
  OFstream& os = output_();
  os.precision(10);
  os << "# perceptfoam pressure samples v1\n"
     << "# agentPatch " << agentPatchName_ << " obstaclePatch "
     << (obstaclePatchName_.empty() ? word("none") : obstaclePatchName_) << " nTaps " << nTaps_
     << " interval " << interval_ << "\n"
     << "# tap i at theta_i = 2 pi i / nTaps from the upstream stagnation point, "
        "counter-clockwise\n"
     << "# columns: time agentY obstacleY agentCd agentCl obstacleCd obstacleCl p_0 ... p_"
     << nTaps_ - 1 << endl;
}

bool Foam::functionObjects::pressureTaps::execute() {
  const scalar t = time_.value();
  const label sampleIndex = std::llround(t / interval_);
  if (sampleIndex == lastSampleIndex_ ||
      mag(t - sampleIndex * interval_) > 1e-6 * time_.deltaTValue()) {
    return true;
  }
  lastSampleIndex_ = sampleIndex;

  // One velocity gradient for both cylinders' wall shear.
  const tmp<volTensorField> gradU = fvc::grad(lookupObject<volVectorField>(UName_));
  const label agentPatch = patchIndex(agentPatchName_);
  const cylinderState agent = cylinder(agentPatch, gradU());
  const scalarField taps = tapPressures(agentPatch, agent.centre);

  const scalar nan = std::numeric_limits<scalar>::quiet_NaN();
  cylinderState obstacle{vector(nan, nan, nan), vector(nan, nan, nan)};
  if (!obstaclePatchName_.empty()) {
    obstacle = cylinder(patchIndex(obstaclePatchName_), gradU());
  }

  if (Pstream::master()) {
    if (!output_.valid()) openOutput();
    // Per unit span: the 2-D mesh is one cell thick in z.
    const scalar span = mesh_.bounds().span().z();
    const scalar forceScale = 0.5 * magUInf_ * magUInf_ * diameter_ * span;
    OFstream& os = output_();
    os << sampleIndex * interval_ << ' ' << agent.centre.y() << ' ' << obstacle.centre.y() << ' '
       << (agent.force & flowDir_) / forceScale << ' ' << (agent.force & liftDir_) / forceScale
       << ' ' << (obstacle.force & flowDir_) / forceScale << ' '
       << (obstacle.force & liftDir_) / forceScale;
    for (const scalar value : taps) os << ' ' << value;
    os << endl;  // Foam::endl flushes: a reader never waits for a buffered sample
  }
  return true;
}

bool Foam::functionObjects::pressureTaps::write() { return true; }
