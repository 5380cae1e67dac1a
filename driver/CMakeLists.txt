find_package(CLI11 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)

# Everything of the driver except main(), so the tests link the same code the executable runs.
add_library(driver_core STATIC
  manifest.cpp
  dataset.cpp
  process.cpp
  sample_file.cpp
  file_util.cpp
  command_file.cpp
  config.cpp
  trajectory.cpp
  move_command.cpp
  numbers.cpp
  case_writer.cpp
)
target_include_directories(driver_core PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(driver_core SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(driver_core PUBLIC nlohmann_json::nlohmann_json CLI11::CLI11 ${HDF5_C_LIBRARIES}
                                          Threads::Threads)
target_compile_definitions(driver_core PUBLIC
  PERCEPTFOAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PERCEPTFOAM_VERSION="${PROJECT_VERSION}")
perceptfoam_warnings(driver_core)
