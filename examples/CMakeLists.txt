# Example apps: how little it takes to embed each runtime. Built with the project (CI compiles
# both; the CUDA one runs only where a GPU is).
add_executable(example_render_cpu render_cpu/main.cpp)
target_link_libraries(example_render_cpu PRIVATE qbvh16_runtime_cpu)

if(QBVH16_HAVE_CUDA)
  add_executable(example_cuda_kernel cuda_kernel/main.cu)
  target_link_libraries(example_cuda_kernel PRIVATE qbvh16_runtime_cuda)
endif()
