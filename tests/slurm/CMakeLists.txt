# The slurm executor on a real single-node SLURM cluster (Debian's slurm-wlm + munge), started
# by the fixture test slurm.start (tools/slurm-local.sh; needs root) and stopped by slurm.stop
# after the last of them: slurm.start records the daemons it started itself, slurm.stop ends those
# and only those (a cluster that was running before the suite stays running). Label "slurm"; run
# alone with `tools/test.sh -L slurm`.
set(PERCEPTFOAM_SLURM_DIR /tmp/perceptfoam-slurm)
set(PERCEPTFOAM_SLURM_RECORD ${CMAKE_BINARY_DIR}/slurm-started-by-tests.txt)
add_test(NAME slurm.start COMMAND ${PROJECT_SOURCE_DIR}/tools/slurm-local.sh start
                                  --record ${PERCEPTFOAM_SLURM_RECORD})
set_tests_properties(slurm.start PROPERTIES FIXTURES_SETUP slurm LABELS slurm
                     ENVIRONMENT "PERCEPTFOAM_SLURM_DIR=${PERCEPTFOAM_SLURM_DIR}")
add_test(NAME slurm.stop COMMAND ${PROJECT_SOURCE_DIR}/tools/slurm-local.sh stop
                                 --record ${PERCEPTFOAM_SLURM_RECORD})
set_tests_properties(slurm.stop PROPERTIES FIXTURES_CLEANUP slurm LABELS slurm
                     ENVIRONMENT "PERCEPTFOAM_SLURM_DIR=${PERCEPTFOAM_SLURM_DIR}")
set(PERCEPTFOAM_SLURM_ENV "SLURM_CONF=${PERCEPTFOAM_SLURM_DIR}/slurm.conf")

add_executable(slurm_executor_tests slurm_executor_test.cpp)
target_link_libraries(slurm_executor_tests PRIVATE driver_core GTest::gtest_main)
target_compile_definitions(slurm_executor_tests PRIVATE
  PERCEPTFOAM_TEST_WORK_DIR="${CMAKE_BINARY_DIR}/slurm-tests")
perceptfoam_warnings(slurm_executor_tests)
gtest_discover_tests(slurm_executor_tests PROPERTIES LABELS slurm TIMEOUT 300
                     FIXTURES_REQUIRED slurm ENVIRONMENT "${PERCEPTFOAM_SLURM_ENV}"
                     DISCOVERY_TIMEOUT 60)

# On the real solver: the tiny data sets as one job array and a two-environment RL run (one job
# per environment, one of them cancelled mid-episode) equal the local executor's (minutes).
add_executable(slurm_e2e_tests slurm_e2e_test.cpp)
target_link_libraries(slurm_e2e_tests PRIVATE driver_stages fault_table GTest::gtest_main)
target_compile_definitions(slurm_e2e_tests PRIVATE
  PERCEPTFOAM_TEST_WORK_DIR="${CMAKE_BINARY_DIR}/slurm-tests"
  PERCEPTFOAM_DRIVER_EXECUTABLE="$<TARGET_FILE:driver>")
perceptfoam_warnings(slurm_e2e_tests)
add_dependencies(slurm_e2e_tests perceptFoam driver)
# One ctest test for the binary (list-valued properties do not survive gtest_discover_tests).
add_test(NAME slurm.e2e COMMAND slurm_e2e_tests)
set_tests_properties(slurm.e2e PROPERTIES LABELS "slurm;solver" TIMEOUT 1800 COST 400
                     FIXTURES_REQUIRED "slurm;fault_table" ENVIRONMENT "${PERCEPTFOAM_SLURM_ENV}")
