# Installation: headers, the runtime libraries, the qbvh16 program, a CMake package and a
# pkg-config file, so that an app can say find_package(qbvh16) and link qbvh16::runtime_cpu
# (and qbvh16::runtime_cuda when it was built), or qbvh16::format alone to read files; and the
# C API as a shared library (libqbvh16.so.1, target qbvh16::c) for other languages' FFIs.
include(CMakePackageConfigHelpers)

set(QBVH16_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/qbvh16)

# Headers. The API is qbvh16.h (the C API), qbvh16/scene.h (Scene), qbvh16/ray.h (Ray, Hit) and,
# with CUDA, qbvh16/cuda/device_scene.h and qbvh16/cuda/device_trace.cuh. What those include
# lives in qbvh16/detail/ (the format library, the kernel, the CPU runtime's buffers): installed
# because the API's headers and an app's inlined traversal need them, but not API (they may
# change in any release). Private headers (runtime-cpu/src/, the tools') are never installed;
# install_test.sh checks both rules.
install(FILES runtime-cpu/include/qbvh16.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES spec/qbvh16/ray.h runtime-cpu/include/qbvh16/scene.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/qbvh16)
install(DIRECTORY spec/qbvh16/detail kernel/qbvh16/detail runtime-cpu/include/qbvh16/detail
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/qbvh16
        PATTERN crc32.h EXCLUDE)  # the writer's and the checks' own, included by no API header
set(QBVH16_EXPORTED qbvh16_format qbvh16_kernel qbvh16_runtime_cpu qbvh16_c)  # qbvh16_c: libqbvh16.so, the C API
if(QBVH16_HAVE_CUDA)
  install(DIRECTORY runtime-cuda/include/qbvh16 DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  list(APPEND QBVH16_EXPORTED qbvh16_runtime_cuda)
endif()
install(TARGETS ${QBVH16_EXPORTED} EXPORT qbvh16Targets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT qbvh16Targets NAMESPACE qbvh16:: DESTINATION ${QBVH16_INSTALL_CMAKEDIR})

configure_package_config_file(cmake/qbvh16Config.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/qbvh16Config.cmake
                              INSTALL_DESTINATION ${QBVH16_INSTALL_CMAKEDIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/qbvh16ConfigVersion.cmake
                                 COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/qbvh16Config.cmake ${CMAKE_CURRENT_BINARY_DIR}/qbvh16ConfigVersion.cmake
        DESTINATION ${QBVH16_INSTALL_CMAKEDIR})

file(RELATIVE_PATH QBVH16_PC_TO_PREFIX "/prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/prefix")
configure_file(cmake/qbvh16.pc.in ${CMAKE_CURRENT_BINARY_DIR}/qbvh16.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/qbvh16.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
