cmake_minimum_required(VERSION 3.20)
project(granprobe VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# Portable optimisation: x86-64-v2, no -ffast-math (determinism and NaN checks).
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_compile_options(-march=x86-64-v2)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# make sanitize: the whole build and suite under ASan + UBSan (docs/reliability.md).
option(GRANPROBE_SANITIZE "build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(GRANPROBE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
# make fuzz: only the libFuzzer targets (clang), fuzz/CMakeLists.txt.
option(GRANPROBE_FUZZ "build the libFuzzer targets only (needs clang)" OFF)
# The library as a package (issue 16, docs/api.md): libgranprobe.so next to libgranprobe.a,
# and the Python module. Neither in sanitizer builds: an ASan-instrumented extension cannot
# load into Debian's uninstrumented python3, and the shared library would only double the
# link work there (docs/reliability.md).
option(GRANPROBE_SHARED "build the shared library libgranprobe.so as well as the static one" ON)
option(GRANPROBE_PYTHON "build the Python module granprobe (pybind11, Debian's python3)" ON)
if(GRANPROBE_SANITIZE OR GRANPROBE_FUZZ)
  set(GRANPROBE_SHARED OFF)
  set(GRANPROBE_PYTHON OFF)
  message(STATUS "granprobe: sanitizer/fuzz build: no shared library, no Python module")
endif()

# ---- dependencies (Debian packages; scripts/setup-deps.sh installs them) ----
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(CLI11 REQUIRED)
find_package(toml11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(NLOPT REQUIRED IMPORTED_TARGET nlopt)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
# The interpreter that has numpy and matplotlib: Debian's, not whatever is first on PATH
# (the figures of `granprobe analyze`, the Python module).
find_program(GRANPROBE_PLOT_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(GRANPROBE_PLOT_PYTHON AND NOT DEFINED Python3_EXECUTABLE)
  set(Python3_EXECUTABLE ${GRANPROBE_PLOT_PYTHON})
endif()
if(GRANPROBE_PYTHON)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
else()
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
endif()
# Optional: OpenMPI for campaigns over ranks (granprobe campaign under mpirun; issue 13).
if(NOT GRANPROBE_FUZZ)
  find_package(MPI COMPONENTS C)
endif()

# SuiteSparse 5.x ships no CMake config: a small find module (installed with the package).
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
find_package(GranprobeSuiteSparse REQUIRED)

if(NOT GRANPROBE_PLOT_PYTHON)
  set(GRANPROBE_PLOT_PYTHON ${Python3_EXECUTABLE})
endif()
# `granprobe analyze` draws its figures with it (validation/plots); without matplotlib the
# figures are skipped at run time, with a message.
execute_process(COMMAND ${GRANPROBE_PLOT_PYTHON} -c "import matplotlib"
  RESULT_VARIABLE GRANPROBE_PLOT_MATPLOTLIB_RC OUTPUT_QUIET ERROR_QUIET)
if(GRANPROBE_PLOT_MATPLOTLIB_RC EQUAL 0)
  message(STATUS "figures: ${GRANPROBE_PLOT_PYTHON} has matplotlib")
else()
  message(STATUS "figures: ${GRANPROBE_PLOT_PYTHON} has no matplotlib; analyze will skip the figures")
endif()

if(NOT GRANPROBE_FUZZ)
# ---- the library: every .cpp under src/ (except the CLI) and solvers/ ----
# Compiled once, position-independent, into an OBJECT library that feeds both the static
# library (the CLI, the tests, the Python module) and the shared one (installed).
file(GLOB_RECURSE GRANPROBE_LIB_SOURCES CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/src/model/*.cpp ${PROJECT_SOURCE_DIR}/src/io/*.cpp
  ${PROJECT_SOURCE_DIR}/src/analysis/*.cpp ${PROJECT_SOURCE_DIR}/src/protocols/*.cpp
  ${PROJECT_SOURCE_DIR}/src/api/*.cpp ${PROJECT_SOURCE_DIR}/solvers/*.cpp)
configure_file(${PROJECT_SOURCE_DIR}/include/granprobe/version.h.in
  ${PROJECT_BINARY_DIR}/include/granprobe/version.h @ONLY)
if(TARGET hdf5::hdf5)
  set(GRANPROBE_HDF5 hdf5::hdf5)
else()
  set(GRANPROBE_HDF5 ${HDF5_C_LIBRARIES})
endif()
# MPI first on the link line: libdmumps_seq (Ipopt's MUMPS) exports a fake sequential
# MPI_Init/MPI_Finalize/…, and the first library listed wins the C names. MUMPS itself calls
# only the Fortran names (mpi_send_ …), which libmpi does not define, so it keeps its own.
set(GRANPROBE_DEPENDENCIES "")
if(MPI_C_FOUND)
  list(APPEND GRANPROBE_DEPENDENCIES MPI::MPI_C)
  message(STATUS "granprobe: MPI found (${MPIEXEC_EXECUTABLE}): campaigns over ranks")
else()
  message(STATUS "granprobe: MPI not found: campaigns on threads only")
endif()
list(APPEND GRANPROBE_DEPENDENCIES Eigen3::Eigen ${GRANPROBE_HDF5} GranprobeSuiteSparse::SuiteSparse
  PkgConfig::NLOPT PkgConfig::IPOPT nlohmann_json::nlohmann_json toml11::toml11)
set(GRANPROBE_PUBLIC_INCLUDES $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include> $<INSTALL_INTERFACE:include>)

add_library(granprobe_objects OBJECT ${GRANPROBE_LIB_SOURCES})
set_target_properties(granprobe_objects PROPERTIES POSITION_INDEPENDENT_CODE ON)
# -fPIC code without the cost of symbol interposition (calls inside the library stay direct).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(granprobe_objects PRIVATE -fno-semantic-interposition)
endif()
target_include_directories(granprobe_objects PUBLIC ${PROJECT_SOURCE_DIR} ${GRANPROBE_PUBLIC_INCLUDES})
target_compile_definitions(granprobe_objects PUBLIC GRANPROBE_VERSION="${PROJECT_VERSION}"
  GRANPROBE_PLOT_PYTHON="${GRANPROBE_PLOT_PYTHON}")
if(MPI_C_FOUND)
  target_compile_definitions(granprobe_objects PUBLIC GRANPROBE_HAVE_MPI=1
    GRANPROBE_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()
target_link_libraries(granprobe_objects PUBLIC ${GRANPROBE_DEPENDENCIES})

# The static library: in the tree it also exposes the internal headers (src/, solvers/) and
# definitions to the CLI, tests and benches; installed, only include/granprobe.
add_library(granprobe_lib STATIC $<TARGET_OBJECTS:granprobe_objects>)
set_target_properties(granprobe_lib PROPERTIES OUTPUT_NAME granprobe EXPORT_NAME granprobe_static)
target_include_directories(granprobe_lib PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> ${GRANPROBE_PUBLIC_INCLUDES})
target_compile_definitions(granprobe_lib PUBLIC $<BUILD_INTERFACE:GRANPROBE_VERSION="${PROJECT_VERSION}">
  $<BUILD_INTERFACE:GRANPROBE_PLOT_PYTHON="${GRANPROBE_PLOT_PYTHON}">)
if(MPI_C_FOUND)
  target_compile_definitions(granprobe_lib PUBLIC $<BUILD_INTERFACE:GRANPROBE_HAVE_MPI=1>
    $<BUILD_INTERFACE:GRANPROBE_MPIEXEC="${MPIEXEC_EXECUTABLE}">)
endif()
target_link_libraries(granprobe_lib PUBLIC ${GRANPROBE_DEPENDENCIES})
set(GRANPROBE_INSTALL_TARGETS granprobe_lib)

# The shared library: the public headers use only the standard library, so its dependencies
# are private (linked into it, not into its users).
if(GRANPROBE_SHARED)
  add_library(granprobe_shared SHARED $<TARGET_OBJECTS:granprobe_objects>)
  set_target_properties(granprobe_shared PROPERTIES OUTPUT_NAME granprobe EXPORT_NAME granprobe
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
  target_include_directories(granprobe_shared PUBLIC ${GRANPROBE_PUBLIC_INCLUDES})
  target_link_libraries(granprobe_shared PRIVATE ${GRANPROBE_DEPENDENCIES})
  list(APPEND GRANPROBE_INSTALL_TARGETS granprobe_shared)
endif()

file(GLOB GRANPROBE_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/cli/*.cpp)
add_executable(granprobe ${GRANPROBE_CLI_SOURCES})
target_link_libraries(granprobe PRIVATE granprobe_lib CLI11::CLI11)
# CHOLMOD's OpenMP loops (a fixed team of 4) serialized by the CLI (src/cli/main.cpp).
find_package(OpenMP COMPONENTS CXX)
if(OpenMP_CXX_FOUND)
  target_link_libraries(granprobe PRIVATE OpenMP::OpenMP_CXX)
endif()
target_compile_definitions(granprobe PRIVATE GRANPROBE_PLOTS_DIR="${PROJECT_SOURCE_DIR}/validation/plots")
endif()

enable_testing()
if(GRANPROBE_FUZZ)
  add_subdirectory(fuzz)
else()
  if(GRANPROBE_PYTHON)
    add_subdirectory(python)
  endif()
  add_subdirectory(tests)
  add_subdirectory(bench)
  include(cmake/GranprobeInstall.cmake)
endif()
