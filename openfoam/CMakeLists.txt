# The OpenFOAM plugin: libperceptFoam.so, loaded by the solver through
#   controlDict:        libs ("libperceptFoam.so");          -> pressureTaps function object
#                                                            -> writeAndStop function object
#   dynamicMeshDict:    motionSolverLibs ("libperceptFoam.so"); -> commandedMotion motion function
#
# Debian's openfoam package has the libraries but no headers: the matching source package is
# fetched and prepared once into the build folder by prepare-openfoam-source.sh (see
# docs/openfoam-on-debian.md).

set(PERCEPTFOAM_OPENFOAM_CACHE "${CMAKE_BINARY_DIR}/_deps/openfoam-src" CACHE PATH
    "Where the OpenFOAM v1912 source tree (headers only are used) is prepared")
execute_process(
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/prepare-openfoam-source.sh ${PERCEPTFOAM_OPENFOAM_CACHE}
  OUTPUT_VARIABLE openfoam_source_output
  RESULT_VARIABLE openfoam_source_result)
if(NOT openfoam_source_result EQUAL 0)
  message(FATAL_ERROR "Preparing the OpenFOAM source tree failed (see the output above). "
                      "Set -DPERCEPTFOAM_BUILD_OPENFOAM_PLUGIN=OFF to build without the plugin.")
endif()
string(REGEX REPLACE ".*\n([^\n]+)\n?$" "\\1" OPENFOAM_SRC_ROOT "\n${openfoam_source_output}")
set(OF_SRC "${OPENFOAM_SRC_ROOT}/src")
message(STATUS "OpenFOAM headers from ${OF_SRC}")

# The flags Debian's OpenFOAM libraries were built with (wmake's linux64GccDPInt32Opt rules).
add_library(OpenFOAM::headers INTERFACE IMPORTED)
target_compile_definitions(OpenFOAM::headers INTERFACE WM_DP WM_LABEL_SIZE=32 NoRepository OPENFOAM=1912)
target_compile_options(OpenFOAM::headers INTERFACE -ftemplate-depth-100 -pthread)
target_include_directories(OpenFOAM::headers SYSTEM INTERFACE
  ${OF_SRC}/OpenFOAM/lnInclude ${OF_SRC}/OSspecific/POSIX/lnInclude
  ${OF_SRC}/finiteVolume/lnInclude ${OF_SRC}/meshTools/lnInclude ${OF_SRC}/dynamicMesh/lnInclude
  ${OF_SRC}/fileFormats/lnInclude ${OF_SRC}/surfMesh/lnInclude)
target_link_directories(OpenFOAM::headers INTERFACE /usr/lib)
target_link_options(OpenFOAM::headers INTERFACE -Wl,--no-as-needed)

add_library(perceptFoam SHARED
  pressureTaps/pressureTaps.C
  commandedMotion/commandedMotion.C
  writeAndStop/writeAndStop.C)
set_source_files_properties(pressureTaps/pressureTaps.C commandedMotion/commandedMotion.C
                            writeAndStop/writeAndStop.C PROPERTIES LANGUAGE CXX)
# OpenFOAM v1912 is written for C++11/14.
set_target_properties(perceptFoam PROPERTIES CXX_STANDARD 14 LIBRARY_OUTPUT_DIRECTORY
                                             ${CMAKE_BINARY_DIR}/lib)
target_include_directories(perceptFoam PRIVATE pressureTaps commandedMotion writeAndStop)
target_link_libraries(perceptFoam PRIVATE OpenFOAM::headers OpenFOAM finiteVolume meshTools
                                          dynamicMesh)
perceptfoam_warnings(perceptFoam)
# -Wpedantic trips over OpenFOAM macros expanded in our files; keep -Wall -Wextra.
target_compile_options(perceptFoam PRIVATE -Wno-pedantic)
