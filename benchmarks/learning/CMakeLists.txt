# bench_learning: train-step throughput, pretraining epoch and streaming latency of the learning
# module, with the same figures for libtorch (Debian libtorch-dev, CPU) when it is installed.
# CI builds it without libtorch; `apt-get install libtorch-dev` and reconfigure to compare.
add_executable(bench_learning bench_learning.cpp bench_common.h)
target_link_libraries(bench_learning PRIVATE perceptfoam_learning benchmark::benchmark)
perceptfoam_warnings(bench_learning)

find_package(Torch QUIET)
if(Torch_FOUND)
  message(STATUS "bench_learning: libtorch ${Torch_VERSION} found, comparison enabled")
  target_sources(bench_learning PRIVATE bench_torch.cpp)
  target_compile_definitions(bench_learning PRIVATE PERCEPTFOAM_WITH_LIBTORCH)
  target_link_libraries(bench_learning PRIVATE ${TORCH_LIBRARIES})
else()
  message(STATUS "bench_learning: libtorch not found, benchmarking the learning module alone")
endif()
