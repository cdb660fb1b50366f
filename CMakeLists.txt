# levelmesh: a level-set geometry kernel and parallel octree mesher, as small Unix tools.
# Dependencies are found once, here (DEPENDENCIES.md explains every quirk handled below).
cmake_minimum_required(VERSION 3.22)
project(levelmesh VERSION 0.1.0 LANGUAGES C CXX)   # C: find_package(MPI COMPONENTS C)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(LM_BUILD_TESTS "Build the test suite" ON)
option(LM_BUILD_BENCH "Build the benchmarks" ON)
option(LM_BUILD_FUZZ "Build libFuzzer targets with clang (tests/fuzz)" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

include(cmake/Dependencies.cmake)

add_compile_options(-Wall -Wextra)
# Sources include each other by repository path ("libcommon/tool.hpp", "formats/surface.hpp").
include_directories(${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/generated)

add_subdirectory(libcommon)
add_subdirectory(formats)
add_subdirectory(tools)
if(LM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(LM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
