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

# What the tools do with a loaded scene on the CPU runtime alone: describe it (`qbvh16 info`)
# and make its ray sets (`qbvh16 rays`); shared with the Python package, which links no image
# library.
add_library(qbvh16_scene_tools STATIC scene_info.cpp rays.cpp)
target_include_directories(qbvh16_scene_tools PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(qbvh16_scene_tools PUBLIC qbvh16_tool_base qbvh16_runtime_cpu nlohmann_json::nlohmann_json)

add_library(qbvh16_tools STATIC image.cpp)
target_include_directories(qbvh16_tools PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(qbvh16_tools PUBLIC qbvh16_scene_tools PRIVATE OpenEXR::OpenEXR PkgConfig::STB)

add_executable(qbvh16 main.cpp huge_pages.cpp io.cpp cmd_compile.cpp cmd_link.cpp cmd_trace.cpp cmd_render.cpp cmd_info.cpp cmd_validate.cpp)
target_link_libraries(qbvh16 PRIVATE qbvh16_tools qbvh16_compiler qbvh16_validate CLI11::CLI11)
target_compile_definitions(qbvh16 PRIVATE QBVH16_VERSION="${PROJECT_VERSION}")
if(QBVH16_HAVE_CUDA)
  target_link_libraries(qbvh16 PRIVATE qbvh16_runtime_cuda)
  target_compile_definitions(qbvh16 PRIVATE QBVH16_WITH_CUDA=1)
endif()
install(TARGETS qbvh16 RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
