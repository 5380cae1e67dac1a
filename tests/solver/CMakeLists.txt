# Real-solver tests: each runs overPimpleDyMFoam for a few time units on the small preset
# (tens of seconds). Label "solver"; run alone with `tools/test.sh -L solver`.

# A real-solver test executable: its own work folder under the build tree, the plugin and the
# driver built first (tests that run the CLI find it through PERCEPTFOAM_DRIVER_EXECUTABLE).
function(perceptfoam_solver_test name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    PERCEPTFOAM_TEST_WORK_DIR="${CMAKE_BINARY_DIR}/solver-tests"
    PERCEPTFOAM_DRIVER_EXECUTABLE="$<TARGET_FILE:driver>")
  perceptfoam_warnings(${name})
  add_dependencies(${name} perceptFoam driver)
endfunction()

perceptfoam_solver_test(solver_tests solver_test.cpp driver_stages fault_table)
# DISCOVERY_TIMEOUT before PROPERTIES: after it, it would end the property list and drop what
# follows (FIXTURES_REQUIRED was lost so, and faults.table could run before these tests).
gtest_discover_tests(solver_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS solver TIMEOUT 600 FIXTURES_REQUIRED fault_table)

# The driver's command line: a bad config is rejected with file, field and range, nothing written.
add_test(NAME cli.gen_case_rejects_out_of_range_field
  COMMAND sh -c "echo '{\"obstacle\": {\"speedRange\": [0, 0.4]}}' > bad.json && ! '$<TARGET_FILE:driver>' gen-case --config bad.json --out never 2> err.txt && grep -q \"bad.json: field 'obstacle.speedRange\\[0\\]' = 0 is out of range\" err.txt && test ! -e never"
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
add_test(NAME cli.gen_case_rejects_unknown_field
  COMMAND sh -c "echo '{\"obstcle\": {}}' > bad2.json && ! '$<TARGET_FILE:driver>' gen-case --config bad2.json --out never 2> err2.txt && grep -q \"unknown field 'obstcle'\" err2.txt"
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(cli.gen_case_rejects_out_of_range_field cli.gen_case_rejects_unknown_field
                     PROPERTIES LABELS driver)

# The validation suite (driver validate) on two 3-unit runs: the machinery, not the physics.
# Label "long": shedding from the developed state against the long validation run (~2.5 min).
perceptfoam_solver_test(validation_solver_tests validation_solver_test.cpp driver_stages)
gtest_discover_tests(validation_solver_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-Shedding.*"
                     TEST_LIST validation_solver_tests_short PROPERTIES LABELS solver TIMEOUT 600)
gtest_discover_tests(validation_solver_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "Shedding.*"
                     TEST_LIST validation_solver_tests_long PROPERTIES LABELS long TIMEOUT 600)

# The tiny data sets on the real solver, made once for the suite (`driver dataset --preset tiny`:
# five short sets, 2 solvers side by side, ~2-4 min) and shared through the ctest fixture
# tiny_datasets: solver.dataset_e2e reads them, solver.pipeline's data step resumes from a copy.
# ctest runs this test first whenever one that requires it is chosen (ctest -R pipeline too).
set(PERCEPTFOAM_TINY_DATASETS "${CMAKE_BINARY_DIR}/solver-tests/tiny-datasets")
add_test(NAME solver.tiny_datasets
  COMMAND sh -c "rm -rf '${PERCEPTFOAM_TINY_DATASETS}' && '$<TARGET_FILE:driver>' dataset --preset tiny --set all --jobs 2 --out '${PERCEPTFOAM_TINY_DATASETS}'")
# COST: the longest tests start first under ctest -j (a clean CI clone has no timing history).
set_tests_properties(solver.tiny_datasets PROPERTIES LABELS solver TIMEOUT 780 COST 1000
                     FIXTURES_SETUP tiny_datasets)

# The data pipeline on the real solver: the tiny sets' shapes and the obstacle's modes, then
# `driver pretrain` and `driver perceive` on their files (seconds). One ctest test for the binary.
perceptfoam_solver_test(dataset_e2e_tests dataset_e2e_test.cpp driver_stages)
target_compile_definitions(dataset_e2e_tests PRIVATE
                           PERCEPTFOAM_TINY_DATASETS="${PERCEPTFOAM_TINY_DATASETS}")
add_test(NAME solver.dataset_e2e COMMAND dataset_e2e_tests)
set_tests_properties(solver.dataset_e2e PROPERTIES LABELS solver TIMEOUT 600
                     FIXTURES_REQUIRED tiny_datasets)

# driver rl --preset tiny on the real solver: a solver crash redone, a killed driver resumed,
# both equal to the undisturbed run (a few minutes).
perceptfoam_solver_test(rl_solver_tests rl_solver_test.cpp driver_stages fault_table)
gtest_discover_tests(rl_solver_tests PROPERTIES LABELS solver TIMEOUT 1500 COST 500
                     FIXTURES_REQUIRED fault_table DISCOVERY_TIMEOUT 60)

# Solver-side faults (rows of the fault table of tests/faults): a data set's solver killed and
# hung, a diverging flow (a few minutes).
perceptfoam_solver_test(fault_solver_tests fault_solver_test.cpp driver_stages
                        fault_table)
# One ctest test for the binary: a list-valued LABELS would not survive gtest_discover_tests.
add_test(NAME solver.faults COMMAND fault_solver_tests)
set_tests_properties(solver.faults PROPERTIES LABELS "solver;faults" TIMEOUT 1500 COST 300
                     FIXTURES_REQUIRED fault_table)

# The two overset donor searches (solver.oversetMethod): the case files name the method (label
# solver, seconds); they give identical samples on a data-set case, the single oscillating
# cylinder, fast moves, a coupled case and `mpirun -np 2` (label "long", ~6 min).
perceptfoam_solver_test(overset_method_tests overset_method_test.cpp driver_stages)
gtest_discover_tests(overset_method_tests DISCOVERY_TIMEOUT 60
                     TEST_FILTER "OversetMethod.CaseFiles*" TEST_LIST overset_method_tests_short
                     PROPERTIES LABELS solver TIMEOUT 600)
gtest_discover_tests(overset_method_tests DISCOVERY_TIMEOUT 60
                     TEST_FILTER "-OversetMethod.CaseFiles*" TEST_LIST overset_method_tests_long
                     PROPERTIES LABELS long TIMEOUT 900)

# tools/pipeline.sh, the README's first command, end to end; its data step resumes from a copy of
# the fixture's finished sets (what a rerun does), so the suite simulates them once. No COST:
# ctest starts the tests that the fault_table fixture's cleanup waits on before any other,
# whatever their cost.
add_test(NAME solver.pipeline
         COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/pipeline_test.sh ${CMAKE_BINARY_DIR}
                 ${PERCEPTFOAM_TINY_DATASETS})
set_tests_properties(solver.pipeline PROPERTIES LABELS solver TIMEOUT 1200
                     FIXTURES_REQUIRED tiny_datasets)
