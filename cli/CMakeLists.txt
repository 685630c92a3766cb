# The qbvh16 program and the tool code it shares with the tests (npy files, rays, images).

# The tools' helpers on the format library alone: .npy ray and hit files, atomic file writing,
# the seeded generator (splitmix64.h, header only, which the validator's leak rays use too).
# Not runtime API, never installed; built without the compiler too, for the GPU check.
add_library(qbvh16_tool_base STATIC npy.cpp atomic_file.cpp)
target_include_directories(qbvh16_tool_base PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(qbvh16_tool_base PUBLIC qbvh16_format)
if(NOT QBVH16_BUILD_COMPILER)
  return()
endif()

add_library(qbvh16_tools STATIC rays.cpp image.cpp)
target_include_directories(qbvh16_tools PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(qbvh16_tools PUBLIC qbvh16_tool_base qbvh16_runtime_cpu PRIVATE OpenEXR::OpenEXR PkgConfig::STB)

# What `qbvh16 info` says of a file, shared with the Python package (Scene.info).
add_library(qbvh16_scene_info STATIC scene_info.cpp)
target_include_directories(qbvh16_scene_info PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(qbvh16_scene_info PUBLIC qbvh16_runtime_cpu nlohmann_json::nlohmann_json)

add_executable(qbvh16 main.cpp huge_pages.cpp io.cpp cmd_compile.cpp cmd_trace.cpp cmd_render.cpp cmd_info.cpp cmd_validate.cpp)
target_link_libraries(qbvh16 PRIVATE qbvh16_tools qbvh16_scene_info qbvh16_compiler qbvh16_validate CLI11::CLI11)
target_compile_definitions(qbvh16 PRIVATE QBVH16_VERSION="${PROJECT_VERSION}")
if(QBVH16_HAVE_CUDA)
  target_link_libraries(qbvh16 PRIVATE qbvh16_runtime_cuda)
  target_compile_definitions(qbvh16 PRIVATE QBVH16_WITH_CUDA=1)
endif()
install(TARGETS qbvh16 RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
