cmake_minimum_required(VERSION 3.25)
project(PerceptFoam VERSION 0.1.0 LANGUAGES CXX)

# PerceptFoam: an agent cylinder that perceives a Karman street through 200 pressure taps.
#   learning/  in-house CNN/GRU/PPO on Eigen (no OpenFOAM)
#   openfoam/  OpenFOAM v1912 plugin: pressure-tap sampler + commanded motion (no learning)
#   driver/    the `driver` executable: case generation, coupling, data sets, training
#   tests/     GoogleTest suites (unit tests and short real-solver runs)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PERCEPTFOAM_WERROR "Treat warnings in our own code as errors (CI turns this on)" OFF)
option(PERCEPTFOAM_BUILD_OPENFOAM_PLUGIN "Build the OpenFOAM plugin (needs Debian's openfoam)" ON)
option(PERCEPTFOAM_BUILD_TESTS "Build the GoogleTest suites" ON)
option(PERCEPTFOAM_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)

# Warnings for the project's own targets (third-party headers are included as SYSTEM).
function(perceptfoam_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(PERCEPTFOAM_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)

enable_testing()

add_subdirectory(learning)
if(PERCEPTFOAM_BUILD_OPENFOAM_PLUGIN)
  add_subdirectory(openfoam)
endif()
add_subdirectory(driver)
if(PERCEPTFOAM_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(PERCEPTFOAM_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(benchmarks)
  endif()
endif()
