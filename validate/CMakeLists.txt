# The validator: integrity and exact box conservativeness (crack detection comes later).
add_library(qbvh16_validate STATIC validate.cpp reference_surface.cpp)
target_include_directories(qbvh16_validate PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(qbvh16_validate PUBLIC qbvh16_runtime_cpu nlohmann_json::nlohmann_json PRIVATE CGAL::CGAL)
