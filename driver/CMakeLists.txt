find_package(CLI11 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)

# The driver in four layers, one folder and one library each; a layer uses only those above it.
#   core/    what every stage shares and knows no OpenFOAM: config schema, run folders (lock,
#            manifest, checkpoints, logs), data files, processes and executors, the environment
#            interface
#   fluid/   everything that knows OpenFOAM's case layout: the case config and writer, the
#            environments (OpenFOAM and the synthetic stand-in), the flow factory
#   stages/  dataset, validate, pretrain, perceive, sensitivity, rl: each a config plus its loop
#   cli/     the `driver` executable: one file per group of subcommands over the stages
add_library(driver_core STATIC
  core/config_schema.cpp
  core/command_file.cpp
  core/file_util.cpp
  core/sample_file.cpp
  core/process.cpp
  core/executor.cpp
  core/run_lock.cpp
  core/dataset.cpp
  core/array_file.cpp
  core/manifest.cpp
  core/move_command.cpp
  core/numbers.cpp
  core/signal_stats.cpp
  core/run_files.cpp
  core/run_folder.cpp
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

# The OpenFOAM side: case generation and the running environments. It talks to the solver only
# through files and processes (no OpenFOAM headers), see docs/formats.md.
add_library(driver_fluid STATIC
  fluid/case_config.cpp
  fluid/trajectory.cpp
  fluid/case_writer.cpp
  fluid/openfoam_environment.cpp
  fluid/synthetic_environment.cpp
  fluid/simulate.cpp
  fluid/flow_factory.cpp
)
target_link_libraries(driver_fluid PUBLIC driver_core)
perceptfoam_warnings(driver_fluid)

# The stages: where data sets, environments and the learning module meet.
add_library(driver_stages STATIC
  stages/training_data.cpp
  stages/dataset_runner.cpp
  stages/validation.cpp
  stages/validation_report.cpp
  stages/pretrain.cpp
  stages/pretrain_config.cpp
  stages/perceive.cpp
  stages/perceive_config.cpp
  stages/perceive_data.cpp
  stages/infer.cpp
  stages/sensitivity.cpp
  stages/rl_config.cpp
  stages/rl.cpp
  stages/rl_run.cpp
  stages/rl_episode.cpp
  stages/rl_reference.cpp
  stages/rl_reward.cpp
  stages/rl_task_environment.cpp
)
target_link_libraries(driver_stages PUBLIC driver_fluid perceptfoam_learning)
perceptfoam_warnings(driver_stages)

add_executable(driver cli/main.cpp cli/fluid_commands.cpp cli/learning_commands.cpp
                      cli/validate_commands.cpp cli/rl_commands.cpp
                      cli/config_docs_command.cpp)
target_link_libraries(driver PRIVATE driver_stages)
perceptfoam_warnings(driver)
