# The kernel: the ray-tracing code that both runtimes compile, once (ray set-up, the slab and
# triangle tests, leaf intersection, the traversal). Header-only QBVH16_HD code over the format
# library's decode (spec/): the CPU runtime compiles it as C++, the CUDA runtime as device code,
# and an app's own CUDA kernels inline it through qbvh16/cuda/device_trace.cuh. Standard library
# only (SSE2 and AVX2 intrinsics on the CPU where the compiler targets them, lanes4.h and
# lanes8.h).

add_library(qbvh16_kernel INTERFACE)
target_include_directories(qbvh16_kernel INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# The numerical flags come with qbvh16_format (spec/CMakeLists.txt).
target_link_libraries(qbvh16_kernel INTERFACE qbvh16_format)
set_target_properties(qbvh16_kernel PROPERTIES EXPORT_NAME kernel)
add_library(qbvh16::kernel ALIAS qbvh16_kernel)
