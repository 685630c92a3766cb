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
option(QBVH16_PYTHON_MODULE "Build the Python module qbvh16._core (python/; needs nanobind)" OFF)
set(QBVH16_CUDA AUTO CACHE STRING "Build runtime-cuda: AUTO (when nvcc is found), ON (required), OFF")
set_property(CACHE QBVH16_CUDA PROPERTY STRINGS AUTO ON OFF)

# Numerical rules (spec/qbvh16.md, "Arithmetic"): the CPU and GPU runtimes must agree to
# the bit, so no fast-math and no silent FMA contraction anywhere in the project.
add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>
                    $<$<COMPILE_LANGUAGE:CXX>:-fno-fast-math>
                    $<$<COMPILE_LANGUAGE:CXX>:-Wall>
                    $<$<COMPILE_LANGUAGE:CXX>:-Wextra>)
# Warnings as errors (CI sets it, .ci/run): C and C++, host code of the CUDA build included.
option(QBVH16_WERROR "Treat C and C++ compiler warnings as errors" OFF)
if(QBVH16_WERROR)
  add_compile_options($<$<COMPILE_LANGUAGE:C,CXX>:-Werror>)
endif()

# Sanitized build (scripts/test_sanitized.sh): every target of the project, C and C++, compiled
# and linked with AddressSanitizer (LeakSanitizer included) and UBSan; any report aborts. The
# numerical flags above stay. CUDA must be off: nvcc does not take these flags.
option(QBVH16_SANITIZE "Build every target with -fsanitize=address,undefined (needs QBVH16_CUDA=OFF)" OFF)
if(QBVH16_SANITIZE)
  if(NOT QBVH16_CUDA STREQUAL "OFF")
    message(FATAL_ERROR "QBVH16_SANITIZE=ON needs -DQBVH16_CUDA=OFF")
  endif()
  set(QBVH16_SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_compile_options(${QBVH16_SANITIZE_FLAGS})
  add_link_options(${QBVH16_SANITIZE_FLAGS})
endif()

include(GNUInstallDirs)
if(QBVH16_PYTHON_MODULE)
  # The static libraries go into the Python module: position-independent, and hidden, so that
  # calls between them bind inside the module rather than through its PLT (interposable
  # symbols cost the traversal's calls; the module exports only its init function).
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
  set(CMAKE_CXX_VISIBILITY_PRESET hidden)
  set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
endif()

# The layers, bottom up: the format library (spec/), the kernel both runtimes compile (kernel/),
# then the runtimes, then the tools.
add_subdirectory(spec)
add_subdirectory(kernel)
add_subdirectory(runtime-cpu)

# The CUDA runtime needs nvcc to build, never a GPU: configuring and compiling work anywhere.
set(QBVH16_HAVE_CUDA OFF)
if(NOT QBVH16_CUDA STREQUAL "OFF")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
      set(CMAKE_CUDA_ARCHITECTURES 90)  # sm_90 machine code plus compute_90 PTX
    endif()
    enable_language(CUDA)
    set(CMAKE_CUDA_STANDARD 17)
    set(CMAKE_CUDA_STANDARD_REQUIRED ON)
    find_package(CUDAToolkit REQUIRED)
    set(QBVH16_HAVE_CUDA ON)
    add_subdirectory(runtime-cuda)
  elseif(QBVH16_CUDA STREQUAL "ON")
    message(FATAL_ERROR "QBVH16_CUDA=ON but no CUDA compiler was found (set CUDACXX or put nvcc on PATH)")
  else()
    message(STATUS "qbvh16: nvcc not found, runtime-cuda is skipped")
  endif()
endif()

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
endif()
add_subdirectory(cli)  # without the compiler: the tools' helpers (qbvh16_tool_base) only

# The Python package's module (python/; pyproject.toml builds it for pip).
if(QBVH16_PYTHON_MODULE)
  if(NOT QBVH16_BUILD_COMPILER)
    message(FATAL_ERROR "QBVH16_PYTHON_MODULE=ON needs QBVH16_BUILD_COMPILER=ON")
  endif()
  add_subdirectory(python)
endif()

option(QBVH16_BUILD_EXAMPLES "Build the example apps" ON)
if(QBVH16_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

include(cmake/install.cmake)

if(QBVH16_BUILD_TESTS AND QBVH16_BUILD_COMPILER)
  enable_testing()
  add_subdirectory(tests)
endif()
if(QBVH16_BUILD_TESTS AND QBVH16_HAVE_CUDA)
  add_subdirectory(tests/gpu)
endif()

# The libFuzzer targets (fuzz/CMakeLists.txt; clang++ only), in the build tree.
option(QBVH16_FUZZ "Build the libFuzzer targets fuzz_loader and fuzz_import (needs clang++)" OFF)
if(QBVH16_FUZZ)
  add_subdirectory(fuzz)
endif()

# The benchmarks (bench/): the harness against Embree and the path-tracing workload.
option(QBVH16_BUILD_BENCH "Build the benchmarks" ON)
if(QBVH16_BUILD_BENCH AND QBVH16_BUILD_COMPILER)
  add_subdirectory(bench)
endif()
