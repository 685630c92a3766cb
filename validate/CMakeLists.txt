# The validator: integrity, exact box conservativeness, and crack measurement against the source
# mesh (cracks.cpp, given as a SourceGeometry: the validator links no importer).
add_library(qbvh16_validate STATIC validate.cpp cracks.cpp reference_surface.cpp)
target_include_directories(qbvh16_validate PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(qbvh16_validate PUBLIC qbvh16_format qbvh16_runtime_cpu nlohmann_json::nlohmann_json
                      PRIVATE qbvh16_tool_base CGAL::CGAL)  # tool_base: splitmix64.h
