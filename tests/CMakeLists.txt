# Unit tests run in milliseconds; tests/solver runs the real OpenFOAM solver for a few time units.
add_subdirectory(learning)
if(NOT PERCEPTFOAM_LEARNING_ONLY)
  add_subdirectory(driver)
  add_subdirectory(faults)
  if(PERCEPTFOAM_BUILD_OPENFOAM_PLUGIN)
    add_subdirectory(solver)
  endif()
endif()
