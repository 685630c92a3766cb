# Benchmarks (issue 6): the harness that measures storage, build and trace speed against
# Embree, and the paper's path-tracing workload. Run by bench/run_bench.py, which writes
# docs/results.md.

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/pathtrace/CMakeLists.txt)
  add_subdirectory(pathtrace)
endif()
