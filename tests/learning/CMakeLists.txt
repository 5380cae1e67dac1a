# Unit tests of the learning module (label: learning). The suite runs in well under two minutes
# on two cores in Release.
set(PERCEPTFOAM_LEARNING_TESTS
  test_layers
  test_network
  test_optim
  test_weights
  test_learning
)
foreach(name IN LISTS PERCEPTFOAM_LEARNING_TESTS)
  add_executable(learning_${name} ${name}.cpp)
  target_link_libraries(learning_${name} PRIVATE perceptfoam_learning GTest::gtest_main)
  perceptfoam_warnings(learning_${name})
  gtest_discover_tests(learning_${name} PROPERTIES LABELS learning DISCOVERY_TIMEOUT 60)
endforeach()
