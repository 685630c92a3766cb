# The CPU runtime: the loader (the format library's checks), and the traversal shared with CUDA.
# Depends on the C++ standard library only, so that apps can embed it.

add_library(qbvh16_runtime_cpu STATIC
  src/c_api.cpp
  src/file_buffer.cpp
  src/scene.cpp
  src/aligned_block.cpp
  src/instruction_sets.cpp
)

# Scene::trace's ray loop, once per instruction set (src/trace_batch.h): baseline, and AVX2 where
# the compiler targets x86-64 (GCC or Clang). -mavx2 alone: no FMA, as the numerical rules ask.
function(qbvh16_trace_batch isa)
  add_library(qbvh16_trace_${isa} OBJECT src/trace_batch.cpp)
  target_compile_definitions(qbvh16_trace_${isa} PRIVATE QBVH16_CPU_ISA=${isa})
  target_compile_options(qbvh16_trace_${isa} PRIVATE ${ARGN})
  target_link_libraries(qbvh16_trace_${isa} PRIVATE qbvh16_format qbvh16_kernel)
  set_target_properties(qbvh16_trace_${isa} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_sources(qbvh16_runtime_cpu PRIVATE $<TARGET_OBJECTS:qbvh16_trace_${isa}>)
endfunction()
qbvh16_trace_batch(sse2)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  qbvh16_trace_batch(avx2 -mavx2)
  target_compile_definitions(qbvh16_runtime_cpu PRIVATE QBVH16_HAVE_AVX2_BATCH)
  set(QBVH16_HAVE_AVX2_BATCH ON PARENT_SCOPE)
endif()
target_include_directories(qbvh16_runtime_cpu PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(qbvh16_runtime_cpu PUBLIC qbvh16_format qbvh16_kernel)
find_package(Threads REQUIRED)
# PUBLIC: a static library's users link its dependencies too.
target_link_libraries(qbvh16_runtime_cpu PUBLIC Threads::Threads)
set_target_properties(qbvh16_runtime_cpu PROPERTIES EXPORT_NAME runtime_cpu POSITION_INDEPENDENT_CODE ON)

# The C API as a shared library, libqbvh16.so.1, for languages whose FFI loads shared libraries
# (Python ctypes, Rust, C#, Java). It holds the whole CPU runtime but exports only the C
# functions of qbvh16.h (qbvh16_c.map). SOVERSION is the C ABI's version: it changes when a
# declaration of qbvh16.h changes incompatibly, not with the file format or the project version.
set(QBVH16_C_ABI_VERSION 1)
add_library(qbvh16_c SHARED src/c_api.cpp)
target_link_libraries(qbvh16_c PRIVATE qbvh16_runtime_cpu)
target_include_directories(qbvh16_c PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_options(qbvh16_c PRIVATE "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/qbvh16_c.map")
if(NOT QBVH16_SANITIZE)  # the sanitizers' runtime is resolved by the executable
  target_link_options(qbvh16_c PRIVATE "LINKER:--no-undefined")
endif()
set_target_properties(qbvh16_c PROPERTIES
  OUTPUT_NAME qbvh16 EXPORT_NAME c VERSION ${QBVH16_C_ABI_VERSION}.0.0 SOVERSION ${QBVH16_C_ABI_VERSION}
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/qbvh16_c.map)
