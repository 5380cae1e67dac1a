# Unit tests of driver_core (no OpenFOAM needed): run in seconds.
add_executable(driver_unit_tests
  config_test.cpp
  trajectory_test.cpp
  command_file_test.cpp
  sample_file_test.cpp
  process_test.cpp
  dataset_test.cpp
  manifest_test.cpp
  executor_test.cpp
)
target_link_libraries(driver_unit_tests PRIVATE driver_fluid GTest::gtest_main)
target_compile_definitions(driver_unit_tests PRIVATE
  PERCEPTFOAM_TEST_PYTHON="/usr/bin/python3")
perceptfoam_warnings(driver_unit_tests)
gtest_discover_tests(driver_unit_tests PROPERTIES LABELS driver)

# The learning stages (pretrain, perceive) on small synthetic data sets: a few seconds.
add_executable(driver_learning_tests learning_stages_test.cpp sensitivity_test.cpp)
target_link_libraries(driver_learning_tests PRIVATE driver_stages GTest::gtest_main)
target_compile_definitions(driver_learning_tests PRIVATE PERCEPTFOAM_TEST_PYTHON="/usr/bin/python3")
perceptfoam_warnings(driver_learning_tests)
gtest_discover_tests(driver_learning_tests PROPERTIES LABELS driver)

# The validation suite's estimators on synthetic signals, its table writer and the in-line
# oscillation's config and case files (no solver run): under a second.
add_executable(validation_unit_tests signal_stats_test.cpp validation_table_test.cpp
                                     divergence_test.cpp)
target_link_libraries(validation_unit_tests PRIVATE driver_stages GTest::gtest_main)
perceptfoam_warnings(validation_unit_tests)
gtest_discover_tests(validation_unit_tests PROPERTIES LABELS driver)

# driver rl on the synthetic environment (no solver): action mapping, PPO learning, resume.
set(PERCEPTFOAM_LONG_RL_TEST RlSynthetic.PpoBeatsTheBestStateBlindPolicyAndTheNoUpdateControl)
add_executable(driver_rl_tests rl_test.cpp rl_reward_test.cpp rl_reference_test.cpp)
target_link_libraries(driver_rl_tests PRIVATE driver_stages GTest::gtest_main)
target_compile_definitions(driver_rl_tests PRIVATE PERCEPTFOAM_TEST_PYTHON="/usr/bin/python3"
  PERCEPTFOAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
perceptfoam_warnings(driver_rl_tests)
gtest_discover_tests(driver_rl_tests TEST_FILTER "-${PERCEPTFOAM_LONG_RL_TEST}"
                     TEST_LIST driver_rl_tests_short PROPERTIES LABELS driver TIMEOUT 600)
# Label "long" (outside tools/test.sh's default suite, see README): the PPO known-answer check
# trains 10 runs of the paper's 1,000 transitions, ~8 min on one core of a 2.1 GHz Xeon with
# AVX-512, 16.5 min (992 s, in the whole suite at -j2) on a 2 GHz AVX2 EPYC.
gtest_discover_tests(driver_rl_tests TEST_FILTER "${PERCEPTFOAM_LONG_RL_TEST}"
                     TEST_LIST driver_rl_tests_long PROPERTIES LABELS long TIMEOUT 2400 COST 1000)
