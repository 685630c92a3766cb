cmake_minimum_required(VERSION 3.20)
project(qbvh16 VERSION 1.0.0 LANGUAGES C CXX)

# qbvh16: compiler, file format and runtimes for compressed BVHs (see README.md).

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(QBVH16_BUILD_COMPILER "Build the compiler, validator and qbvh16 program" ON)
option(QBVH16_BUILD_TESTS "Build the test suite" ON)

# Numerical rules (spec/qbvh16.md, "Arithmetic"): the CPU and GPU runtimes must agree to
# the bit, so no fast-math and no silent FMA contraction anywhere in the project.
add_compile_options(-ffp-contract=off -fno-fast-math -Wall -Wextra)

include(GNUInstallDirs)

# The on-disk layout: one header, included by every part.
add_library(qbvh16_spec INTERFACE)
target_include_directories(qbvh16_spec INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/spec>)

add_subdirectory(runtime-cpu)

if(QBVH16_BUILD_COMPILER)
  # Every dependency of the tools, found once here so that all folders see the same targets.
  # Order matters: OpenMesh before CGAL, which ships a FindOpenMesh of its own.
  find_package(OpenMesh CONFIG REQUIRED)
  find_package(CGAL CONFIG REQUIRED)
  find_package(draco CONFIG REQUIRED)
  find_package(nlohmann_json CONFIG REQUIRED)
  find_package(CLI11 CONFIG REQUIRED)
  find_package(OpenEXR 3.1 CONFIG REQUIRED)
  find_package(Threads REQUIRED)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
  add_subdirectory(compiler)
  add_subdirectory(validate)
  add_subdirectory(cli)
endif()

if(QBVH16_BUILD_TESTS AND QBVH16_BUILD_COMPILER)
  enable_testing()
  add_subdirectory(tests)
endif()
