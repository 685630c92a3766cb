# Benchmarks (issue 6): the harness that measures storage, build and trace speed against
# Embree, and the paper's path-tracing workload. Run by bench/run_bench.py, which writes
# docs/results.md.

find_package(embree 3 CONFIG)
if(embree_FOUND)
  add_executable(qbvh16_bench qbvh16_bench.cpp embree_peer.cpp)
  target_include_directories(qbvh16_bench PRIVATE ${CMAKE_SOURCE_DIR}/compiler)
  target_link_libraries(qbvh16_bench PRIVATE qbvh16_tools qbvh16_compiler qbvh16_import embree CLI11::CLI11
                        nlohmann_json::nlohmann_json Threads::Threads)
  add_dependencies(qbvh16_bench qbvh16)
  # The harness on one small scene, so that it cannot rot (its figures mean nothing).
  if(QBVH16_BUILD_TESTS)
    add_test(NAME bench_harness_quick
             COMMAND ${QBVH16_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/run_bench.py --quick --build ${CMAKE_BINARY_DIR})
    set_tests_properties(bench_harness_quick PROPERTIES TIMEOUT 300)
  endif()
else()
  message(STATUS "qbvh16: Embree 3 not found (libembree-dev): the benchmark harness is not built")
endif()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/pathtrace/CMakeLists.txt)
  add_subdirectory(pathtrace)
endif()

# Image error of a render against the float-mode render (bench/error_sweep.py): RMSE/PSNR as
# JSON and an absolute-difference EXR. Python cannot read EXR here.
add_executable(qbvh16_image_diff image_diff.cpp)
target_link_libraries(qbvh16_image_diff PRIVATE OpenEXR::OpenEXR)

# Our clusters against meshoptimizer's meshlets (issue 15), where libmeshoptimizer-dev is.
find_package(meshoptimizer CONFIG QUIET)
if(meshoptimizer_FOUND)
  add_executable(qbvh16_meshlet_compare meshlet_compare.cpp)
  target_include_directories(qbvh16_meshlet_compare PRIVATE ${CMAKE_SOURCE_DIR}/compiler)
  target_link_libraries(qbvh16_meshlet_compare PRIVATE qbvh16_compiler qbvh16_import qbvh16_runtime_cpu
                        meshoptimizer::meshoptimizer CLI11::CLI11 nlohmann_json::nlohmann_json)
  if(QBVH16_BUILD_TESTS)  # the tool on one mesh, so that it cannot rot
    add_test(NAME meshlet_compare_quick
             COMMAND ${QBVH16_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_meshlet_compare.py
                     $<TARGET_FILE:qbvh16_meshlet_compare> ${CMAKE_BINARY_DIR}/cgal-data/data/meshes/fandisk.off)
  endif()
else()
  message(STATUS "qbvh16: meshoptimizer not found (libmeshoptimizer-dev): qbvh16_meshlet_compare is not built")
endif()
