# perceptfoam_learning: the in-house CNN/GRU learning module on Eigen (no OpenFOAM).
find_package(OpenMP COMPONENTS CXX)

# The campaigns freeze these binaries and resume them in later sessions, on whichever machine a
# session draws: -march=native there once meant AVX-512 code that stopped with "Illegal
# instruction" on an AVX2-only CPU. x86-64-v3 (AVX2/FMA) runs on every machine of this
# workplace, and the same compiler makes the same code wherever it was built.
set(PERCEPTFOAM_LEARNING_MARCH "x86-64-v3" CACHE STRING
    "-march for learning/ and its users: x86-64-v3 (portable AVX2/FMA), native, or empty for none")

add_library(perceptfoam_learning STATIC
  adam.cpp
  conv1d.cpp
  gru.cpp
  losses.cpp
  perception_net.cpp
  ppo.cpp
  pretrain.cpp
  sensitivity.cpp
  state_dict.cpp
  threads.cpp
)
target_include_directories(perceptfoam_learning PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(perceptfoam_learning PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
if(OpenMP_CXX_FOUND)
  target_link_libraries(perceptfoam_learning PUBLIC OpenMP::OpenMP_CXX)
endif()
# The module parallelises itself over fixed blocks (bit-identical for any thread count);
# Eigen's OpenMP GEMM would change its rounding with the thread count.
target_compile_definitions(perceptfoam_learning PUBLIC EIGEN_DONT_PARALLELIZE)
if(PERCEPTFOAM_LEARNING_MARCH)
  # PUBLIC: every user of Eigen types from this library must agree on vector width and alignment.
  target_compile_options(perceptfoam_learning PUBLIC -march=${PERCEPTFOAM_LEARNING_MARCH})
  # GCC 12 reports false "(may be) used uninitialized" warnings inside its own AVX-512
  # intrinsics headers when Eigen's packet code is inlined (GCC bug 105593), which native
  # selects on an AVX-512 CPU. PUBLIC, so that every -Werror target that includes learning/
  # headers builds.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND NOT PERCEPTFOAM_LEARNING_MARCH STREQUAL "x86-64-v3")
    target_compile_options(perceptfoam_learning PUBLIC -Wno-maybe-uninitialized -Wno-uninitialized)
  endif()
endif()
perceptfoam_warnings(perceptfoam_learning)
