# Fault injection (label `faults`): damaged checkpoints, weights and data files, malformed command
# files and configs, a full disk, two runs on one folder. No OpenFOAM solver; the solver-side faults
# (tests/solver) record into the same table. docs/faults.md lists every fault.

# The shared table (header only): tests/solver links it too.
add_library(fault_table INTERFACE)
target_include_directories(fault_table INTERFACE ${PROJECT_SOURCE_DIR})
target_compile_definitions(fault_table INTERFACE
  PERCEPTFOAM_FAULT_TABLE_DEFAULT="${CMAKE_BINARY_DIR}/fault-table.jsonl")

add_executable(fault_table_report fault_table_report.cpp)
target_link_libraries(fault_table_report PRIVATE fault_table nlohmann_json::nlohmann_json)
perceptfoam_warnings(fault_table_report)

# ctest fixture `fault_table`: faults.reset empties the table before any test that requires the
# fixture, faults.table prints it after them and fails on lost data or a fault not survived.
add_test(NAME faults.reset COMMAND fault_table_report --reset)
set_tests_properties(faults.reset PROPERTIES FIXTURES_SETUP fault_table LABELS faults)
# The labels whose fault-recording tests are built: the expected rows of the others are not asked.
set(PERCEPTFOAM_FAULT_LABELS faults)
if(PERCEPTFOAM_BUILD_OPENFOAM_PLUGIN)
  set(PERCEPTFOAM_FAULT_LABELS faults,solver,slurm)
endif()
add_test(NAME faults.table
         COMMAND fault_table_report --expected ${CMAKE_CURRENT_SOURCE_DIR}/expected_faults.tsv
                 --labels ${PERCEPTFOAM_FAULT_LABELS})
set_tests_properties(faults.table PROPERTIES FIXTURES_CLEANUP fault_table LABELS faults)
# The report itself fails on every kind of bad table (fabricated tables, its own scratch file).
add_test(NAME faults.table_report
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fault_table_report_test.sh
                 $<TARGET_FILE:fault_table_report>)
set_tests_properties(faults.table_report PROPERTIES LABELS faults)

add_executable(fault_tests
  run_lock_test.cpp
  checkpoint_fault_test.cpp
  file_fault_test.cpp
  input_fault_test.cpp
  disk_full_test.cpp
  same_folder_test.cpp
)
target_link_libraries(fault_tests PRIVATE driver_stages fault_table GTest::gtest_main)
target_compile_definitions(fault_tests PRIVATE
  PERCEPTFOAM_DRIVER_BINARY="$<TARGET_FILE:driver>")
add_dependencies(fault_tests driver fault_table_report)
perceptfoam_warnings(fault_tests)
gtest_discover_tests(fault_tests
  TEST_PREFIX "faults."
  PROPERTIES LABELS faults FIXTURES_REQUIRED fault_table TIMEOUT 300)
