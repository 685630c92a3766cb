# layers.cmake - fails when a forbidden edge between the layers returns (README, "Architecture").
#   cmake -DSOURCE_DIR=... -DLINKS=.../links.txt -P tests/layers.cmake
#
# Two views of the same rule. LINKS holds each project library's direct link libraries, as the
# build configured them (tests/CMakeLists.txt writes it); the edges are followed transitively.
# The include lines of each folder are read from the sources, so that a header pulled in through
# an include path that happens to be there (or a new target edge in a folder nobody lists) fails
# too.
cmake_minimum_required(VERSION 3.20)  # IN_LIST, POP_FRONT

set(failures "")
macro(fail message)
  string(APPEND failures "  ${message}\n")
endmacro()

# --- the target graph ----------------------------------------------------------------------
file(STRINGS "${LINKS}" lines)
set(targets "")
foreach(line IN LISTS lines)
  if(line MATCHES "^([A-Za-z0-9_]+):(.*)$")
    set(t "${CMAKE_MATCH_1}")
    string(STRIP "${CMAKE_MATCH_2}" deps)
    # A library linked from another folder is written name::@(directory id).
    string(REGEX REPLACE "::@\\([^)]*\\)" "" deps "${deps}")
    string(REGEX REPLACE "\\$<LINK_ONLY:([^>]*)>" "\\1" deps "${deps}")
    string(REGEX REPLACE "[ \t]+" ";" deps "${deps}")
    list(APPEND targets ${t})
    set(direct_${t} ${deps})
  endif()
endforeach()

# Everything `t` links, directly or through the project's other libraries.
function(reach t out)
  set(seen "")
  set(todo ${direct_${t}})
  while(todo)
    list(POP_FRONT todo d)
    if(NOT d IN_LIST seen)
      list(APPEND seen ${d})
      if(DEFINED direct_${d})
        list(APPEND todo ${direct_${d}})
      endif()
    endif()
  endwhile()
  set(${out} ${seen} PARENT_SCOPE)
endfunction()

# forbid(FROM a NOT b c ...): a must not reach b, c, ...
function(forbid)
  cmake_parse_arguments(A "" "FROM" "NOT" ${ARGN})
  if(NOT A_FROM IN_LIST targets)
    return()  # not built in this configuration
  endif()
  reach(${A_FROM} reached)
  foreach(b IN LISTS A_NOT)
    if(b IN_LIST reached)
      set(failures "${failures}  target ${A_FROM} links ${b} (forbidden)\n" PARENT_SCOPE)
    endif()
  endforeach()
endfunction()

if(NOT "qbvh16_format" IN_LIST targets)
  fail("target qbvh16_format is missing from ${LINKS}")
elseif(direct_qbvh16_format)
  fail("target qbvh16_format links ${direct_qbvh16_format}: it may use the C++ standard library only")
endif()
if(NOT "qbvh16_kernel" IN_LIST targets)
  fail("target qbvh16_kernel is missing from ${LINKS}")
elseif(NOT direct_qbvh16_kernel STREQUAL "qbvh16_format")
  fail("target qbvh16_kernel links ${direct_qbvh16_kernel}: it may use the format library only")
endif()
set(tools qbvh16_import qbvh16_compiler qbvh16_validate qbvh16_tool_base qbvh16_tools qbvh16_scene_tools)
forbid(FROM qbvh16_runtime_cpu NOT qbvh16_runtime_cuda ${tools})
forbid(FROM qbvh16_runtime_cuda NOT ${tools})
forbid(FROM qbvh16_import NOT qbvh16_runtime_cpu qbvh16_runtime_cuda qbvh16_compiler qbvh16_validate qbvh16_tools)
forbid(FROM qbvh16_compiler NOT qbvh16_runtime_cpu qbvh16_runtime_cuda qbvh16_validate qbvh16_tools)
forbid(FROM qbvh16_validate NOT qbvh16_import qbvh16_compiler qbvh16_tools)
forbid(FROM qbvh16_tool_base NOT qbvh16_runtime_cpu qbvh16_runtime_cuda ${tools})
forbid(FROM qbvh16_tools NOT qbvh16_import qbvh16_compiler qbvh16_validate)
forbid(FROM qbvh16_scene_tools NOT qbvh16_import qbvh16_compiler qbvh16_validate)

# --- the include lines ---------------------------------------------------------------------
# check_includes(DIR folder ALLOW dir...): every quoted include of the folder's sources must be
# a file of one of the ALLOW folders (relative to it) or of the including file's own folder;
# with STANDARD_ONLY, every angle include must be a standard header (no extension, no slash).
function(check_includes)
  cmake_parse_arguments(A "STANDARD_ONLY" "DIR" "ALLOW" ${ARGN})
  file(GLOB_RECURSE files "${SOURCE_DIR}/${A_DIR}/*.h" "${SOURCE_DIR}/${A_DIR}/*.cpp"
       "${SOURCE_DIR}/${A_DIR}/*.cuh" "${SOURCE_DIR}/${A_DIR}/*.cu")
  if(NOT files)
    set(failures "${failures}  ${A_DIR}/ has no sources: is SOURCE_DIR right?\n" PARENT_SCOPE)
    return()
  endif()
  set(found "")
  foreach(f IN LISTS files)
    file(RELATIVE_PATH rel "${SOURCE_DIR}" "${f}")
    get_filename_component(here "${f}" DIRECTORY)
    file(STRINGS "${f}" includes REGEX "^[ \t]*#[ \t]*include")
    foreach(line IN LISTS includes)
      if(line MATCHES "#[ \t]*include[ \t]*\"([^\"]+)\"")
        set(name "${CMAKE_MATCH_1}")
        set(ok FALSE)
        foreach(dir IN LISTS A_ALLOW)
          if(EXISTS "${SOURCE_DIR}/${dir}/${name}")
            set(ok TRUE)
          endif()
        endforeach()
        if(EXISTS "${here}/${name}")
          set(ok TRUE)
        endif()
        if(NOT ok)
          string(REPLACE ";" ", " allowed "${A_ALLOW}")
          string(APPEND found "  ${rel}: #include \"${name}\" is outside ${allowed}\n")
        endif()
      elseif(A_STANDARD_ONLY AND line MATCHES "#[ \t]*include[ \t]*<([^>]+)>")
        set(name "${CMAKE_MATCH_1}")
        if(NOT name MATCHES "^[a-z_]+$")
          string(APPEND found "  ${rel}: #include <${name}> is not the C++ standard library\n")
        endif()
      endif()
    endforeach()
  endforeach()
  set(failures "${failures}${found}" PARENT_SCOPE)
endfunction()

check_includes(DIR spec ALLOW spec STANDARD_ONLY)
check_includes(DIR kernel ALLOW spec kernel)  # <emmintrin.h> besides the standard library
check_includes(DIR runtime-cpu ALLOW spec kernel runtime-cpu/include)
check_includes(DIR runtime-cuda ALLOW spec kernel runtime-cpu/include runtime-cuda/include)
check_includes(DIR compiler ALLOW spec compiler)
check_includes(DIR validate ALLOW spec kernel runtime-cpu/include cli/include validate)

if(failures)
  message(FATAL_ERROR "forbidden edges between the layers:\n${failures}")
endif()
list(LENGTH targets n)
message(STATUS "layers: ${n} libraries and the include lines of spec/, kernel/, runtime-cpu/, runtime-cuda/, compiler/, validate/ as intended")
