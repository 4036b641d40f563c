# SuiteSparse 5.x (Debian 12) ships no CMake config: find its headers and libraries directly.
# Defines the imported target GranprobeSuiteSparse::SuiteSparse. Installed with granprobe's
# package so that granprobeConfig.cmake finds the same libraries for the static library.
find_path(SUITESPARSE_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
set(_granprobe_ss_vars SUITESPARSE_INCLUDE_DIR)
set(SUITESPARSE_LIBRARIES "")
foreach(lib cholmod umfpack klu amd colamd camd ccolamd btf suitesparseconfig)
  find_library(SUITESPARSE_${lib}_LIBRARY ${lib})
  list(APPEND _granprobe_ss_vars SUITESPARSE_${lib}_LIBRARY)
  list(APPEND SUITESPARSE_LIBRARIES ${SUITESPARSE_${lib}_LIBRARY})
endforeach()
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(GranprobeSuiteSparse REQUIRED_VARS ${_granprobe_ss_vars})
if(GranprobeSuiteSparse_FOUND AND NOT TARGET GranprobeSuiteSparse::SuiteSparse)
  add_library(GranprobeSuiteSparse::SuiteSparse INTERFACE IMPORTED)
  set_target_properties(GranprobeSuiteSparse::SuiteSparse PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${SUITESPARSE_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${SUITESPARSE_LIBRARIES}")
endif()
