find_package(CLI11 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)

# Everything of the driver except main(), so the tests link the same code the executable runs.
add_library(driver_core STATIC
  config.cpp
  trajectory.cpp
  command_file.cpp
  file_util.cpp
  sample_file.cpp
  process.cpp
  executor.cpp
  run_lock.cpp
  dataset.cpp
  manifest.cpp
  move_command.cpp
  numbers.cpp
  signal_stats.cpp
  synthetic_environment.cpp
)
target_include_directories(driver_core PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(driver_core SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(driver_core PUBLIC nlohmann_json::nlohmann_json CLI11::CLI11 ${HDF5_C_LIBRARIES}
                                          Threads::Threads)
target_compile_definitions(driver_core PUBLIC
  PERCEPTFOAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PERCEPTFOAM_VERSION="${PROJECT_VERSION}"
  PERCEPTFOAM_PLUGIN_DIR="${CMAKE_BINARY_DIR}/lib")
perceptfoam_warnings(driver_core)

# The OpenFOAM side of the driver: case generation and the running environment. It talks to the
# solver only through files and processes (no OpenFOAM headers), see docs/formats.md.
add_library(driver_openfoam STATIC
  case_writer.cpp
  openfoam_environment.cpp
  simulate.cpp
  dataset_runner.cpp
  validation.cpp
)
target_link_libraries(driver_openfoam PUBLIC driver_core)
perceptfoam_warnings(driver_openfoam)

add_executable(driver main.cpp fluid_commands.cpp learning_commands.cpp validate_commands.cpp
                      rl_commands.cpp)
target_link_libraries(driver PRIVATE driver_rl)
perceptfoam_warnings(driver)

# The learning stages (pretrain, perceive): where data sets meet the learning module.
add_library(driver_learning STATIC
  training_common.cpp
  pretrain.cpp
  perceive.cpp
  sensitivity.cpp
)
target_link_libraries(driver_learning PUBLIC driver_core perceptfoam_learning)
perceptfoam_warnings(driver_learning)

# Reinforcement learning (driver rl): the one place where the fluid environment and the learning
# module meet at run time, through the FluidEnvironment interface.
add_library(driver_rl STATIC rl.cpp)
target_link_libraries(driver_rl PUBLIC driver_openfoam driver_learning)
perceptfoam_warnings(driver_rl)
