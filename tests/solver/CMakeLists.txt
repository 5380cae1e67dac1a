# Real-solver tests: each runs overPimpleDyMFoam for a few time units on the small preset
# (tens of seconds). Label "solver"; run alone with `tools/test.sh -L solver`.
add_executable(solver_tests solver_test.cpp)
target_link_libraries(solver_tests PRIVATE driver_openfoam GTest::gtest_main)
target_compile_definitions(solver_tests PRIVATE
  PERCEPTFOAM_TEST_WORK_DIR="${CMAKE_BINARY_DIR}/solver-tests"
  PERCEPTFOAM_DRIVER_EXECUTABLE="$<TARGET_FILE:driver>")
perceptfoam_warnings(solver_tests)
add_dependencies(solver_tests perceptFoam driver)
gtest_discover_tests(solver_tests PROPERTIES LABELS solver TIMEOUT 600 DISCOVERY_TIMEOUT 60)
