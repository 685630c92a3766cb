# The Python package's extension module, qbvh16._core (nanobind, python/src/module.cpp), and
# the package around it (python/qbvh16/). scikit-build-core builds it for `pip install .`
# (pyproject.toml); a plain configure with -DQBVH16_PYTHON_MODULE=ON builds it in the build tree.
# nanobind comes from PyPI, found through the interpreter that has it.
find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
if(NOT nanobind_ROOT)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT RESULT_VARIABLE found)
  if(NOT found EQUAL 0)
    message(FATAL_ERROR "QBVH16_PYTHON_MODULE=ON needs nanobind for ${Python_EXECUTABLE} (pip install nanobind)")
  endif()
endif()
find_package(nanobind CONFIG REQUIRED)

nanobind_add_module(qbvh16_core NB_STATIC src/module.cpp)
set_target_properties(qbvh16_core PROPERTIES OUTPUT_NAME _core)
target_link_libraries(qbvh16_core PRIVATE qbvh16_compiler qbvh16_validate qbvh16_scene_tools qbvh16_tool_base
                                          qbvh16_runtime_cpu)
if(QBVH16_HAVE_CUDA)
  target_link_libraries(qbvh16_core PRIVATE qbvh16_runtime_cuda)
  target_compile_definitions(qbvh16_core PRIVATE QBVH16_WITH_CUDA=1)
endif()

# In the build tree the module sits beside a copy of the package's Python files, so that
# PYTHONPATH=build/python imports it without an install.
set(package_files __init__.py cuda.py distributed.py _core.pyi py.typed)
foreach(f IN LISTS package_files)
  configure_file(qbvh16/${f} ${CMAKE_CURRENT_BINARY_DIR}/qbvh16/${f} COPYONLY)
endforeach()
set_target_properties(qbvh16_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/qbvh16)

install(TARGETS qbvh16_core LIBRARY DESTINATION qbvh16 COMPONENT python)
list(TRANSFORM package_files PREPEND qbvh16/)
install(FILES ${package_files} DESTINATION qbvh16 COMPONENT python)
# The independent reader of the format (spec/qbvh16.md), as its own module.
install(FILES qbvh16_reader.py DESTINATION . COMPONENT python)
