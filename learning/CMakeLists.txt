# perceptfoam_learning: the in-house CNN/GRU learning module on Eigen (no OpenFOAM).
find_package(OpenMP COMPONENTS CXX)

option(PERCEPTFOAM_LEARNING_NATIVE
       "Compile learning/ and its users for this CPU (-march=native: AVX2/FMA GEMM kernels)" ON)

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
if(PERCEPTFOAM_LEARNING_NATIVE)
  # PUBLIC: every user of Eigen types from this library must agree on vector width and alignment.
  target_compile_options(perceptfoam_learning PUBLIC -march=native)
  # GCC 12 reports false "(may be) used uninitialized" warnings inside its own AVX-512
  # intrinsics headers when Eigen's packet code is inlined (GCC bug 105593). PUBLIC, so that
  # every -Werror target that includes learning/ headers builds; AVX-512 GEMM is ~1.4x AVX2 here.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(perceptfoam_learning PUBLIC -Wno-maybe-uninitialized -Wno-uninitialized)
  endif()
endif()
perceptfoam_warnings(perceptfoam_learning)
