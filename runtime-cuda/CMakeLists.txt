# The CUDA runtime: a checked file uploaded from its memory map, and the kernel's traversal as
# a CUDA kernel. Depends on the format library (checks), the kernel, the CPU runtime (LoadError,
# upload of a loaded Scene) and CUDA only.

add_library(qbvh16_runtime_cuda STATIC src/device_scene.cu src/mapped_file.cpp)
target_include_directories(qbvh16_runtime_cuda PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(qbvh16_runtime_cuda PROPERTIES EXPORT_NAME runtime_cuda)
target_link_libraries(qbvh16_runtime_cuda PUBLIC qbvh16_format qbvh16_kernel qbvh16_runtime_cpu CUDA::cudart_static)
# Bit-exact with the CPU: no FMA contraction, IEEE division and square root, no flush to zero.
target_compile_options(qbvh16_runtime_cuda PUBLIC
  $<$<COMPILE_LANGUAGE:CUDA>:-fmad=false --prec-div=true --prec-sqrt=true --ftz=false -Xcompiler=-ffp-contract=off>)
set_target_properties(qbvh16_runtime_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
