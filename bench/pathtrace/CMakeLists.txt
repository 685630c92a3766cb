# qbvh16_pathtrace: the paper's rendering workload (progressive path tracing, 3 area lights,
# up to 3 bounces) timed per pass on the CPU runtime and, where nvcc is, the CUDA runtime.
# The per-pixel step is one header (path_tracer.h) compiled for both.

if(NOT TARGET qbvh16_tools)
  message(STATUS "qbvh16: bench/pathtrace needs the tools (QBVH16_BUILD_COMPILER=ON), skipped")
  return()
endif()

# The renderer (set-up, CPU passes and, with CUDA, the kernel), shared by the program and the
# CPU/GPU comparison.
add_library(qbvh16_pathtrace_core STATIC pathtrace_cpu.cpp)
target_include_directories(qbvh16_pathtrace_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(qbvh16_pathtrace_core PUBLIC qbvh16_tools qbvh16_runtime_cpu)
if(QBVH16_HAVE_CUDA)
  # qbvh16_runtime_cuda carries the bit-exact nvcc flags (-fmad=false, --prec-div=true,
  # --prec-sqrt=true, --ftz=false) as PUBLIC options, so the kernel here gets them too.
  target_sources(qbvh16_pathtrace_core PRIVATE pathtrace_cuda.cu)
  target_link_libraries(qbvh16_pathtrace_core PUBLIC qbvh16_runtime_cuda)
  target_compile_definitions(qbvh16_pathtrace_core PUBLIC QBVH16_PATHTRACE_CUDA=1)
endif()

add_executable(qbvh16_pathtrace main.cpp)
target_link_libraries(qbvh16_pathtrace PRIVATE qbvh16_pathtrace_core CLI11::CLI11 nlohmann_json::nlohmann_json)

# CUDA image against CPU image, bit for bit (device_compare.sh builds the same without CMake on
# a GPU machine that lacks the tools' packages).
if(QBVH16_HAVE_CUDA)
  add_executable(qbvh16_pathtrace_compare device_compare.cu)
  target_link_libraries(qbvh16_pathtrace_compare PRIVATE qbvh16_pathtrace_core)
endif()

# Tests: CGAL's bunny (unpacked into the build tree by tests/CMakeLists.txt at configure time),
# 2 passes at 128x96 on the CPU.
if(QBVH16_BUILD_TESTS)
  set(QBVH16_PATHTRACE_MESH ${CMAKE_BINARY_DIR}/cgal-data/data/meshes/bunny00.off)
  set(QBVH16_PATHTRACE_TMP ${CMAKE_CURRENT_BINARY_DIR}/tmp)
  foreach(check smoke threads framed)
    add_test(NAME pathtrace_${check}
             COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/pathtrace_test.sh ${check} $<TARGET_FILE:qbvh16>
                     $<TARGET_FILE:qbvh16_pathtrace> ${QBVH16_PATHTRACE_MESH} ${QBVH16_PATHTRACE_TMP}/${check})
    set_tests_properties(pathtrace_${check} PROPERTIES TIMEOUT 300)
  endforeach()
endif()
