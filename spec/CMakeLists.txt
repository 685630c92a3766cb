# The format library: what the bytes of a .qbvh16 file mean, and nothing else. Layout
# (format.h), decode (decode.h), the SceneView of a checked file, the frame transforms, the
# CRC and check_file. C++17 standard library only; its headers are QBVH16_HD code that compiles
# as C++ and CUDA. The compiler, both runtimes and the validator stand on it.

add_library(qbvh16_format STATIC
  src/crc32.cpp
  src/file_check.cpp
)
target_include_directories(qbvh16_format PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(qbvh16_format PROPERTIES EXPORT_NAME format POSITION_INDEPENDENT_CODE ON)
# The numerical rules (spec/qbvh16.md, "Arithmetic") travel with the library: an app that
# inlines the header-only decode and traversal must not fuse or reassociate them either (GCC
# contracts a*b+c into an FMA by default in C++ wherever -march allows, and 14970 of 15129 hits
# of a test changed). Target options come after the app's own flags, so they win.
target_compile_options(qbvh16_format PUBLIC "$<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off;-fno-fast-math>")
add_library(qbvh16::format ALIAS qbvh16_format)
