# The CPU runtime: the loader (the format library's checks), and the traversal shared with CUDA.
# Depends on the C++ standard library only, so that apps can embed it.

add_library(qbvh16_runtime_cpu STATIC
  src/c_api.cpp
  src/file_buffer.cpp
  src/scene.cpp
  src/wide_bvh.cpp
  src/aligned_block.cpp
)
target_include_directories(qbvh16_runtime_cpu PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(qbvh16_runtime_cpu PUBLIC qbvh16_format)
find_package(Threads REQUIRED)
# PUBLIC: a static library's users link its dependencies too.
target_link_libraries(qbvh16_runtime_cpu PUBLIC Threads::Threads)
set_target_properties(qbvh16_runtime_cpu PROPERTIES EXPORT_NAME runtime_cpu POSITION_INDEPENDENT_CODE ON)
