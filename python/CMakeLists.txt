# perceptfoam: the rl task as a Python module with Gymnasium's API (pybind11 from Debian), built
# into build/python/perceptfoam/ (PYTHONPATH=build/python). The compiled part, perceptfoam._core,
# wraps driver/stages/rl_task_environment.hpp; perceptfoam/__init__.py is the Python side.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  # Debian's interpreter, the one with numpy (a pyenv python first on PATH usually has none).
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG)
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(STATUS "perceptfoam Python module: not built (needs python3-dev and pybind11-dev)")
  return()
endif()

# The static libraries go into a shared object, so they are compiled position-independent.
# -fno-semantic-interposition keeps the optimiser's view of them that of an executable (the same
# inlining, so the same arithmetic as the driver).
set_target_properties(driver_core driver_fluid driver_stages perceptfoam_learning
                      PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  foreach(library driver_core driver_fluid driver_stages perceptfoam_learning)
    target_compile_options(${library} PRIVATE -fno-semantic-interposition)
  endforeach()
endif()

set(package_dir ${CMAKE_BINARY_DIR}/python/perceptfoam)
pybind11_add_module(perceptfoam_core MODULE NO_EXTRAS core_module.cpp)
set_target_properties(perceptfoam_core PROPERTIES OUTPUT_NAME _core
                                                  LIBRARY_OUTPUT_DIRECTORY ${package_dir})
target_link_libraries(perceptfoam_core PRIVATE driver_stages)
perceptfoam_warnings(perceptfoam_core)
configure_file(perceptfoam/__init__.py ${package_dir}/__init__.py COPYONLY)
