# Unit tests of the learning module (label: learning). The suite runs in well under two minutes
# on two cores in Release.
set(PERCEPTFOAM_LEARNING_TESTS
  layers_test
  network_test
  optim_test
  weights_test
  learning_test
  ppo_test
)
foreach(name IN LISTS PERCEPTFOAM_LEARNING_TESTS)
  add_executable(learning_${name} ${name}.cpp)
  target_link_libraries(learning_${name} PRIVATE perceptfoam_learning GTest::gtest_main)
  perceptfoam_warnings(learning_${name})
  gtest_discover_tests(learning_${name} PROPERTIES LABELS learning DISCOVERY_TIMEOUT 60)
endforeach()

# The PyTorch-twin check: numpy recomputes the network from a weights file with PyTorch's layer
# definitions. Registered only where a Python 3 with numpy is found.
add_executable(learning_twin_dump twin_dump.cpp)
target_link_libraries(learning_twin_dump PRIVATE perceptfoam_learning)
perceptfoam_warnings(learning_twin_dump)
foreach(candidate /usr/bin/python3 python3)
  execute_process(COMMAND ${candidate} -c "import numpy" RESULT_VARIABLE numpy_missing
                  OUTPUT_QUIET ERROR_QUIET)
  if(numpy_missing EQUAL 0)
    add_test(NAME learning_numpy_twin
             COMMAND sh -c "$<TARGET_FILE:learning_twin_dump> . && ${candidate} ${CMAKE_CURRENT_SOURCE_DIR}/twin_check.py ."
             WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(learning_numpy_twin PROPERTIES LABELS learning)
    break()
  endif()
endforeach()

# Where libtorch is installed (Debian libtorch-dev; not in CI): the twin in libtorch itself.
find_package(Torch QUIET)
if(Torch_FOUND)
  add_executable(learning_libtorch_twin_test libtorch_twin_test.cpp)
  target_link_libraries(learning_libtorch_twin_test PRIVATE perceptfoam_learning GTest::gtest_main
                                                            ${TORCH_LIBRARIES})
  perceptfoam_warnings(learning_libtorch_twin_test)
  gtest_discover_tests(learning_libtorch_twin_test PROPERTIES LABELS learning DISCOVERY_TIMEOUT 60)
endif()
