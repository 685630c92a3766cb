# The scene compiler: import -> quads -> SAH build -> quantize -> write.


add_subdirectory(import)

add_library(qbvh16_compiler STATIC
  quads.cpp
  triangle_adjacency.cpp
  matching.cpp
  sah_builder.cpp
  quantize.cpp
  writer.cpp
  compile.cpp
  subdivide.cpp
  lattice.cpp
  frame.cpp
  side_by_side.cpp
  wide_collapse.cpp
  clusters.cpp
  memory_plan.cpp
  option_names.cpp
  link.cpp
)
target_include_directories(qbvh16_compiler PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(qbvh16_compiler
  PUBLIC qbvh16_import qbvh16_format nlohmann_json::nlohmann_json
  PRIVATE Threads::Threads)
target_compile_definitions(qbvh16_compiler PRIVATE QBVH16_VERSION="${PROJECT_VERSION}")
