# The GPU check program: compiled wherever nvcc is (CI included), run on the GPU machine by
# run_gpu_checks.sh.
add_executable(qbvh16_gpu_compare gpu_compare.cu)
target_link_libraries(qbvh16_gpu_compare PRIVATE qbvh16_runtime_cuda qbvh16_tool_base)
