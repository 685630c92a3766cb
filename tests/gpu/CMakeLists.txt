# The GPU check program: compiled wherever nvcc is (CI included), run on the GPU machine by
# run_gpu_checks.sh.
add_executable(qbvh16_gpu_compare gpu_compare.cu)
target_link_libraries(qbvh16_gpu_compare PRIVATE qbvh16_runtime_cuda qbvh16_tool_base)
# The committed vectors on the GPU, against their committed hits (label gpu; CTest reports it
# skipped where there is no CUDA device, as in CI).
if(QBVH16_BUILD_COMPILER)  # the suite's CTest project (tests/CMakeLists.txt) is on
  add_test(NAME golden_vectors_gpu COMMAND qbvh16_gpu_compare --golden ${CMAKE_SOURCE_DIR}/spec/vectors)
  set_tests_properties(golden_vectors_gpu PROPERTIES LABELS gpu SKIP_RETURN_CODE 77)
endif()

# The loader's host-memory bound (DeviceScene::load from the file's map): run on the GPU machine
# by run_gpu_checks.sh, on a scene it generates.
add_executable(qbvh16_gpu_load_bound gpu_load_bound.cu)
target_link_libraries(qbvh16_gpu_load_bound PRIVATE qbvh16_runtime_cuda qbvh16_tool_base)
