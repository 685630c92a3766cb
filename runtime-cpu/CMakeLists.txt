# The CPU runtime: loader with full structural checks, and the traversal shared with CUDA.
# Depends on the C++ standard library only, so that apps can embed it.

add_library(qbvh16_runtime_cpu STATIC
  src/crc32.cpp
  src/file_buffer.cpp
  src/file_check.cpp
  src/npy.cpp
  src/scene.cpp
)
target_include_directories(qbvh16_runtime_cpu PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(qbvh16_runtime_cpu PUBLIC qbvh16_spec)
find_package(Threads REQUIRED)
target_link_libraries(qbvh16_runtime_cpu PRIVATE Threads::Threads)
