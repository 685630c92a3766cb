# The test suite. Real data: CGAL's mesh set from Debian's libcgal-demo, unpacked into the
# build tree at configure time (scripts/setup.sh installs the package).

find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

set(QBVH16_CGAL_ARCHIVE /usr/share/doc/libcgal-dev/data.tar.gz)
set(QBVH16_CGAL_DATA ${CMAKE_BINARY_DIR}/cgal-data/data/meshes)
if(NOT EXISTS ${QBVH16_CGAL_DATA}/bunny00.off)
  if(NOT EXISTS ${QBVH16_CGAL_ARCHIVE})
    message(FATAL_ERROR "${QBVH16_CGAL_ARCHIVE} is missing: run scripts/setup.sh (installs libcgal-demo)")
  endif()
  file(ARCHIVE_EXTRACT INPUT ${QBVH16_CGAL_ARCHIVE} DESTINATION ${CMAKE_BINARY_DIR}/cgal-data
       PATTERNS data/meshes)
endif()

# qbvh16_add_test(NAME source... LIBS lib...): one GoogleTest executable, registered with CTest.
function(qbvh16_add_test name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    QBVH16_CGAL_DATA="${QBVH16_CGAL_DATA}"
    QBVH16_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
    QBVH16_CLI="$<TARGET_FILE:qbvh16>")
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS fast)
  set_property(GLOBAL APPEND PROPERTY QBVH16_GTEST_TARGETS ${name})
endfunction()

# --- format, compiler, runtime, validator, program ---------------------------------------------
set(QBVH16_CORE_LIBS qbvh16_compiler qbvh16_validate qbvh16_tools)
qbvh16_add_test(runtime_test runtime_test.cpp LIBS ${QBVH16_CORE_LIBS})
# The per-instruction-set ray loops (runtime-cpu/src/trace_batch.h), called one by one.
target_include_directories(runtime_test PRIVATE ${CMAKE_SOURCE_DIR}/runtime-cpu/src)
if(QBVH16_HAVE_AVX2_BATCH)
  target_compile_definitions(runtime_test PRIVATE QBVH16_HAVE_AVX2_BATCH)
endif()
# Their objects define no inline function out of line (the one definition rule, see there).
add_test(NAME cpu_isa_objects_define_only_their_entry
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_isa_object.sh $<TARGET_OBJECTS:qbvh16_trace_sse2>
                 $<$<BOOL:${QBVH16_HAVE_AVX2_BATCH}>:$<TARGET_OBJECTS:qbvh16_trace_avx2>>)
set_tests_properties(cpu_isa_objects_define_only_their_entry PROPERTIES LABELS fast)
qbvh16_add_test(compile_test compile_test.cpp LIBS ${QBVH16_CORE_LIBS})
qbvh16_add_test(format_test format_test.cpp LIBS ${QBVH16_CORE_LIBS})
qbvh16_add_test(clusters_test clusters_test.cpp LIBS ${QBVH16_CORE_LIBS})
# Instanced scenes (format 1.5): link, checks, the two-level traversal, validator, program.
qbvh16_add_test(instances_test instances_test.cpp LIBS ${QBVH16_CORE_LIBS})
add_dependencies(instances_test qbvh16)
# The committed vectors of spec/vectors/ (also read by python_reader), through the C++ runtime.
qbvh16_add_test(golden_vectors_test golden_vectors_test.cpp
  LIBS qbvh16_runtime_cpu qbvh16_tool_base nlohmann_json::nlohmann_json)
target_compile_definitions(golden_vectors_test PRIVATE QBVH16_VECTORS="${CMAKE_SOURCE_DIR}/spec/vectors")
qbvh16_add_test(validate_test validate_test.cpp LIBS ${QBVH16_CORE_LIBS})
qbvh16_add_test(cli_test cli_test.cpp LIBS ${QBVH16_CORE_LIBS})
add_dependencies(cli_test qbvh16)
# Polygons split into triangles that tile them (import/polygon_triangulation.h), unit and end to end.
qbvh16_add_test(triangulation_test triangulation_test.cpp LIBS ${QBVH16_CORE_LIBS})

# --- importers ---------------------------------------------------------------------------------
qbvh16_add_test(import_test import_test.cpp
  LIBS qbvh16_import draco::draco nlohmann_json::nlohmann_json)
# Hostile assets: what a glTF may make the program read (external_resource.h), through the CLI.
qbvh16_add_test(hostile_asset_test hostile_asset_test.cpp LIBS ${QBVH16_CORE_LIBS})
add_dependencies(hostile_asset_test qbvh16)
# The CUDA runtime's file map (runtime-cuda/src/mapped_file.cpp is host C++): tested here, where
# there is no GPU and in the sanitized pass, which builds without CUDA.
qbvh16_add_test(mapped_file_test mapped_file_test.cpp ${CMAKE_SOURCE_DIR}/runtime-cuda/src/mapped_file.cpp
  LIBS ${QBVH16_CORE_LIBS})
target_include_directories(mapped_file_test PRIVATE ${CMAKE_SOURCE_DIR}/runtime-cuda/src)
add_dependencies(mapped_file_test qbvh16)
# The SAH collapse into wide nodes and their 8-bit child boxes (compiler/wide_collapse.h).
qbvh16_add_test(wide_collapse_test wide_collapse_test.cpp LIBS ${QBVH16_CORE_LIBS})
qbvh16_add_test(cracks_test cracks_test.cpp LIBS ${QBVH16_CORE_LIBS})
qbvh16_add_test(extreme_test extreme_test.cpp LIBS ${QBVH16_CORE_LIBS})
# Same bytes for every thread count and on every run: SHA-256 per mesh and mode against the
# recorded tests/determinism.sha256.
add_test(NAME determinism_by_hash
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/determinism.sh $<TARGET_FILE:qbvh16> ${QBVH16_CGAL_DATA}
                 ${CMAKE_CURRENT_BINARY_DIR}/tmp/determinism)

# --- the layers: no forbidden edge between the libraries or in the include lines ---------------
# Each library's direct link libraries as configured, read by layers.cmake (README, "Architecture").
set(QBVH16_LINKS "")
foreach(lib qbvh16_format qbvh16_kernel qbvh16_runtime_cpu qbvh16_runtime_cuda qbvh16_import qbvh16_compiler
            qbvh16_validate qbvh16_tool_base qbvh16_tools)
  if(TARGET ${lib})
    get_target_property(type ${lib} TYPE)
    set(property LINK_LIBRARIES)
    if(type STREQUAL "INTERFACE_LIBRARY")  # header-only: what it passes on is all it links
      set(property INTERFACE_LINK_LIBRARIES)
    endif()
    string(APPEND QBVH16_LINKS "${lib}: $<JOIN:$<TARGET_PROPERTY:${lib},${property}>, >\n")
  endif()
endforeach()
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/layers/links.txt CONTENT "${QBVH16_LINKS}")
add_test(NAME layers
         COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DLINKS=${CMAKE_CURRENT_BINARY_DIR}/layers/links.txt
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layers.cmake)

# --- installation: an outside project consumes the installed package -------------------------
add_test(NAME install_and_consume
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/install-scratch ${QBVH16_CGAL_DATA}/bunny00.off)
set_tests_properties(install_and_consume PROPERTIES TIMEOUT 300)

# --- the C API, from C -------------------------------------------------------------------------
add_executable(c_api_test c_api_test.c)
target_link_libraries(c_api_test PRIVATE qbvh16_runtime_cpu m)
set_target_properties(c_api_test PROPERTIES LINKER_LANGUAGE CXX C_STANDARD 99)
add_test(NAME c_api
         COMMAND sh -c "$<TARGET_FILE:qbvh16> compile ${QBVH16_CGAL_DATA}/bunny00.off -o ${CMAKE_CURRENT_BINARY_DIR}/tmp/c_api.qbvh16 -q && $<TARGET_FILE:c_api_test> ${CMAKE_CURRENT_BINARY_DIR}/tmp/c_api.qbvh16 ${CMAKE_SOURCE_DIR}/spec/vectors/grid2x2-materials.clusters.qbvh16")

# --- the CPU example app runs (the CUDA one is compiled only: no GPU here) ---------------------
if(TARGET example_render_cpu)  # none with QBVH16_BUILD_EXAMPLES=OFF
  add_test(NAME example_render_cpu
           COMMAND sh -c "$<TARGET_FILE:qbvh16> compile ${QBVH16_CGAL_DATA}/bunny00.off -o ${CMAKE_CURRENT_BINARY_DIR}/tmp/example.qbvh16 -q && $<TARGET_FILE:example_render_cpu> ${CMAKE_CURRENT_BINARY_DIR}/tmp/example.qbvh16 ${CMAKE_CURRENT_BINARY_DIR}/tmp/example.ppm 64 48 && head -c 2 ${CMAKE_CURRENT_BINARY_DIR}/tmp/example.ppm | grep -q P6")
endif()

# --- the second reader, written from the spec alone, against the shared vectors -----------------
find_program(QBVH16_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT QBVH16_PYTHON)
  find_program(QBVH16_PYTHON NAMES python3 REQUIRED)
endif()
add_test(NAME python_reader
         COMMAND ${QBVH16_PYTHON} -m unittest -v test_qbvh16_reader
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/python)  # not `discover`: python/qbvh16 is the package
# The program it compiles the clustered vectors' quad-leaf twins with, and checks rejections by.
set_tests_properties(python_reader PROPERTIES ENVIRONMENT QBVH16_CLI=$<TARGET_FILE:qbvh16>)

# --- the Python package (pyproject.toml), installed by scripts/build.sh into the set-up's venv ---
# Not in the sanitized build: the package is built once, without sanitizers, by pip.
if(NOT QBVH16_SANITIZE)
  set(QBVH16_PACKAGE_PYTHON ${CMAKE_SOURCE_DIR}/build/venv/bin/python CACHE FILEPATH
      "The Python that has the qbvh16 package installed (scripts/setup_python.sh, scripts/build.sh)")
  # A missing environment fails the tests (with the reason) rather than skipping them.
  add_test(NAME python_package
           COMMAND sh -c "test -x '${QBVH16_PACKAGE_PYTHON}' || { echo 'no ${QBVH16_PACKAGE_PYTHON}: run scripts/setup.sh and scripts/build.sh' >&2; exit 1; }; exec '${QBVH16_PACKAGE_PYTHON}' -m pytest -v --capture=sys -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python")
  # Unbuffered, so that a log cut short still says which test ran; every Python process it
  # starts (Dask's workers) with faulthandler on, so that tests/python/conftest.py's watchdog
  # can have their stacks written when a test runs past its limit.
  set_tests_properties(python_package PROPERTIES
    ENVIRONMENT "QBVH16_CLI=$<TARGET_FILE:qbvh16>;QBVH16_CGAL_DATA=${QBVH16_CGAL_DATA};PYTHONUNBUFFERED=1;PYTHONFAULTHANDLER=1"
    TIMEOUT 600)
  add_test(NAME python_wheel
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/python/wheel_test.sh ${QBVH16_PACKAGE_PYTHON}
                   ${QBVH16_CGAL_DATA}/bunny00.off ${CMAKE_CURRENT_BINARY_DIR}/tmp/wheel)
  set_tests_properties(python_wheel PROPERTIES TIMEOUT 900)
endif()

# --- the C API's shared library, loaded by Python's ctypes as another language's FFI would ------
add_test(NAME c_shared_ctypes
         COMMAND ${QBVH16_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/c_shared_test.py $<TARGET_FILE:qbvh16_c>
                 $<TARGET_FILE:qbvh16> ${QBVH16_CGAL_DATA}/bunny00.off ${CMAKE_CURRENT_BINARY_DIR}/tmp/c_shared)

# --- the loader fuzzer: replays the seeds (spec/vectors, fuzz/corpus) and fuzzes briefly --------
add_test(NAME fuzz_loader_brief COMMAND ${CMAKE_SOURCE_DIR}/fuzz/run_fuzz.sh 20)
set_tests_properties(fuzz_loader_brief PROPERTIES TIMEOUT 300)
# --- the importer fuzzer: replays fuzz/corpus/import-*, then fuzzes each of the 7 formats 6 s ----
add_test(NAME fuzz_import_brief COMMAND ${CMAKE_SOURCE_DIR}/fuzz/run_fuzz_import.sh 6)
set_tests_properties(fuzz_import_brief PROPERTIES TIMEOUT 600)

# CTest labels: `fast` (every test not below), `fuzz` (the libFuzzer runs), `gpu` (needs a GPU:
# tests/gpu, skipped without one) and, in the sanitized build (QBVH16_SANITIZE=ON), `sanitize`
# on every test as well. The GoogleTest cases got `fast` from qbvh16_add_test.
get_property(QBVH16_PLAIN_TESTS DIRECTORY PROPERTY TESTS)
foreach(t ${QBVH16_PLAIN_TESTS})
  if(t MATCHES "^fuzz_")
    set_property(TEST ${t} PROPERTY LABELS fuzz)
  else()
    set_property(TEST ${t} PROPERTY LABELS fast)
  endif()
  if(QBVH16_SANITIZE)
    set_property(TEST ${t} APPEND PROPERTY LABELS sanitize)
  endif()
endforeach()
if(QBVH16_SANITIZE)
  # Discovered cases exist only when CTest reads gtest's include files, and a list does not pass
  # through gtest_discover_tests' PROPERTIES: relabel them in one more include file, read after.
  get_property(QBVH16_GTEST_TARGETS GLOBAL PROPERTY QBVH16_GTEST_TARGETS)
  set(QBVH16_RELABEL "")
  foreach(target ${QBVH16_GTEST_TARGETS})
    string(APPEND QBVH16_RELABEL "foreach(t \${${target}_TESTS})\n"
                                 "  set_tests_properties(\${t} PROPERTIES LABELS \"fast;sanitize\")\n"
                                 "endforeach()\n")
  endforeach()
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/sanitize_labels.cmake "${QBVH16_RELABEL}")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_BINARY_DIR}/sanitize_labels.cmake)
endif()
