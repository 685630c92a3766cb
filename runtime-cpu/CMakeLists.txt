# The CPU runtime: the loader (the format library's checks), and the traversal shared with CUDA.
# Depends on the C++ standard library only, so that apps can embed it.

add_library(qbvh16_runtime_cpu STATIC
  src/c_api.cpp
  src/file_buffer.cpp
  src/scene.cpp
  src/aligned_block.cpp
)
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
