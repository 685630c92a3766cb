# The libFuzzer targets, built by CMake in its build tree (QBVH16_FUZZ=ON, clang++ only): the
# same sources and flags as fuzz/run_fuzz.sh and fuzz/run_fuzz_import.sh, which build them by
# hand into build-fuzz/ for CTest. Our sources are instrumented; Debian's libraries are not.
#   cmake -S . -B build-fuzz-cmake -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DQBVH16_FUZZ=ON -DQBVH16_CUDA=OFF
#   cmake --build build-fuzz-cmake --target fuzz_loader fuzz_import
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "QBVH16_FUZZ=ON needs clang++ (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()
set(QBVH16_FUZZ_FLAGS -g -O1 -UNDEBUG -fno-sanitize-recover=all)  # asserts on, as the scripts build

add_executable(fuzz_loader fuzz_loader.cpp
  ${CMAKE_SOURCE_DIR}/spec/src/crc32.cpp ${CMAKE_SOURCE_DIR}/spec/src/file_check.cpp
  ${CMAKE_SOURCE_DIR}/runtime-cpu/src/file_buffer.cpp ${CMAKE_SOURCE_DIR}/runtime-cpu/src/scene.cpp
  ${CMAKE_SOURCE_DIR}/runtime-cpu/src/aligned_block.cpp ${CMAKE_SOURCE_DIR}/runtime-cpu/src/instruction_sets.cpp
  ${CMAKE_SOURCE_DIR}/runtime-cpu/src/trace_batch.cpp)
target_include_directories(fuzz_loader PRIVATE ${CMAKE_SOURCE_DIR}/spec ${CMAKE_SOURCE_DIR}/kernel
  ${CMAKE_SOURCE_DIR}/runtime-cpu/include)
target_compile_definitions(fuzz_loader PRIVATE QBVH16_CPU_ISA=sse2)  # the baseline ray loop only

file(GLOB QBVH16_IMPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/compiler/import/*.cpp)
add_executable(fuzz_import fuzz_import.cpp ${QBVH16_IMPORT_SOURCES})
target_include_directories(fuzz_import PRIVATE ${CMAKE_SOURCE_DIR}/compiler/import)
target_link_libraries(fuzz_import PRIVATE OpenMeshCore draco mpfr gmp)

foreach(t fuzz_loader fuzz_import)
  target_compile_options(${t} PRIVATE ${QBVH16_FUZZ_FLAGS} -fsanitize=fuzzer-no-link,address,undefined)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
