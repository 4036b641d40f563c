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
find_package(Python3 REQUIRED COMPONENTS Interpreter)
# Optional: OpenMPI for campaigns over ranks (granprobe campaign under mpirun; issue 13).
if(NOT GRANPROBE_FUZZ)
  find_package(MPI COMPONENTS C)
endif()

# SuiteSparse 5.x ships no CMake config: find the libraries directly.
find_path(SUITESPARSE_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
foreach(lib cholmod umfpack klu amd colamd camd ccolamd btf suitesparseconfig)
  find_library(SUITESPARSE_${lib}_LIBRARY ${lib} REQUIRED)
  list(APPEND SUITESPARSE_LIBRARIES ${SUITESPARSE_${lib}_LIBRARY})
endforeach()
add_library(suitesparse INTERFACE)
target_include_directories(suitesparse INTERFACE ${SUITESPARSE_INCLUDE_DIR})
target_link_libraries(suitesparse INTERFACE ${SUITESPARSE_LIBRARIES})

# The interpreter that has matplotlib: Debian's, not whatever is first on PATH.
find_program(GRANPROBE_PLOT_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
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
file(GLOB_RECURSE GRANPROBE_LIB_SOURCES CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/src/model/*.cpp ${PROJECT_SOURCE_DIR}/src/io/*.cpp
  ${PROJECT_SOURCE_DIR}/src/analysis/*.cpp ${PROJECT_SOURCE_DIR}/src/protocols/*.cpp
  ${PROJECT_SOURCE_DIR}/solvers/*.cpp)
add_library(granprobe_lib STATIC ${GRANPROBE_LIB_SOURCES})
target_include_directories(granprobe_lib PUBLIC ${PROJECT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
target_compile_definitions(granprobe_lib PUBLIC GRANPROBE_VERSION="${PROJECT_VERSION}"
  GRANPROBE_PLOT_PYTHON="${GRANPROBE_PLOT_PYTHON}")
# MPI first on the link line: libdmumps_seq (Ipopt's MUMPS) exports a fake sequential
# MPI_Init/MPI_Finalize/…, and the first library listed wins the C names. MUMPS itself calls
# only the Fortran names (mpi_send_ …), which libmpi does not define, so it keeps its own.
if(MPI_C_FOUND)
  target_link_libraries(granprobe_lib PUBLIC MPI::MPI_C)
  target_compile_definitions(granprobe_lib PUBLIC GRANPROBE_HAVE_MPI=1
    GRANPROBE_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  message(STATUS "granprobe: MPI found (${MPIEXEC_EXECUTABLE}): campaigns over ranks")
else()
  message(STATUS "granprobe: MPI not found: campaigns on threads only")
endif()
target_link_libraries(granprobe_lib PUBLIC Eigen3::Eigen ${HDF5_C_LIBRARIES} suitesparse
  PkgConfig::NLOPT PkgConfig::IPOPT nlohmann_json::nlohmann_json toml11::toml11)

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
  add_subdirectory(tests)
  add_subdirectory(bench)
endif()
