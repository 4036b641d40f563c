# `cmake --install build --prefix P` (docs/api.md): the public headers (include/granprobe),
# libgranprobe.a and libgranprobe.so, the CLI, and the CMake package
#   find_package(granprobe CONFIG REQUIRED)
#   target_link_libraries(app PRIVATE granprobe::granprobe)         # the shared library
#   target_link_libraries(app PRIVATE granprobe::granprobe_static)  # the static one
# The internal headers (src/, solvers/) are not installed.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(GRANPROBE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/granprobe)

install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/granprobe ${PROJECT_BINARY_DIR}/include/granprobe
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(TARGETS ${GRANPROBE_INSTALL_TARGETS} EXPORT granprobeTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS granprobe RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(EXPORT granprobeTargets NAMESPACE granprobe:: DESTINATION ${GRANPROBE_CMAKE_DIR})

set(GRANPROBE_CONFIG_HAVE_MPI ${MPI_C_FOUND})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/granprobeConfig.cmake.in
  ${PROJECT_BINARY_DIR}/granprobeConfig.cmake INSTALL_DESTINATION ${GRANPROBE_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/granprobeConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/granprobeConfig.cmake ${PROJECT_BINARY_DIR}/granprobeConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/FindGranprobeSuiteSparse.cmake DESTINATION ${GRANPROBE_CMAKE_DIR})
