// Case writer: turns a CaseConfig into a runnable OpenFOAM case (filled in below).
namespace perceptfoam {}
