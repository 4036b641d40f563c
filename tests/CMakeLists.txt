# One executable per tests/<module>_test.cpp; ctest discovers each TEST.
include(GoogleTest)
file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/test_util.cpp)
  target_link_libraries(${name} PRIVATE granprobe_lib GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE GRANPROBE_CLI="$<TARGET_FILE:granprobe>"
    GRANPROBE_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data" GRANPROBE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(${name} granprobe)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endforeach()

# The CLI runs CHOLMOD's OpenMP regions on the calling thread (src/cli/serial_openmp.cpp): the
# dynamic linker must bind CHOLMOD's GOMP_parallel to the executable's, not to libgomp's.
# (Debian's CHOLMOD is built with OpenMP; the test assumes it, as the CLI's OpenMP link does.)
if(OpenMP_CXX_FOUND)
  add_test(NAME cli_serial_openmp_binding COMMAND env LD_BIND_NOW=1 LD_DEBUG=bindings $<TARGET_FILE:granprobe> --version)
  set_tests_properties(cli_serial_openmp_binding PROPERTIES
    PASS_REGULAR_EXPRESSION "libcholmod[^\n]* to [^\n]*granprobe [^\n]*GOMP_parallel")
endif()

# The library as a package (issue 16, docs/api.md). Not in sanitizer builds (no shared
# library, no Python module there: docs/reliability.md).
if(NOT GRANPROBE_SANITIZE)
  add_test(NAME install_consumer COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
    $<$<BOOL:${GRANPROBE_PYTHON}>:-DPYTHON=${Python3_EXECUTABLE}> -P ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer_test.cmake)
  set_tests_properties(install_consumer PROPERTIES TIMEOUT 900)
endif()
if(GRANPROBE_PYTHON)
  # pytest when Debian's python3 has it, else unittest (the tests are unittest.TestCases).
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest" RESULT_VARIABLE GRANPROBE_NO_PYTEST
    OUTPUT_QUIET ERROR_QUIET)
  if(GRANPROBE_NO_PYTEST)
    set(GRANPROBE_PYTEST ${Python3_EXECUTABLE} -m unittest discover -v -s ${CMAKE_CURRENT_SOURCE_DIR}/python)
  else()
    set(GRANPROBE_PYTEST ${Python3_EXECUTABLE} -m pytest -q ${CMAKE_CURRENT_SOURCE_DIR}/python)
  endif()
  set(GRANPROBE_PY_ENV PYTHONPATH=${PROJECT_BINARY_DIR}/python
    GRANPROBE_TEST_STATE=${CMAKE_CURRENT_BINARY_DIR}/python_state.h5 GRANPROBE_CLI=$<TARGET_FILE:granprobe>
    MPLBACKEND=Agg)
  # One small frictional packing (200 disks, sigma22/sigma11 = 1.2) for the Python tests and example.
  add_test(NAME python_state COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/make_state.py
    ${CMAKE_CURRENT_BINARY_DIR}/python_state.h5)
  set_tests_properties(python_state PROPERTIES FIXTURES_SETUP python_state ENVIRONMENT "${GRANPROBE_PY_ENV}")
  add_test(NAME python_module COMMAND ${GRANPROBE_PYTEST})
  set_tests_properties(python_module PROPERTIES FIXTURES_REQUIRED python_state ENVIRONMENT "${GRANPROBE_PY_ENV}"
    TIMEOUT 900)
  add_test(NAME python_example COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/python/flow_rule.py
    ${CMAKE_CURRENT_BINARY_DIR}/python_state.h5 ${CMAKE_CURRENT_BINARY_DIR}/python_example)
  set_tests_properties(python_example PROPERTIES FIXTURES_REQUIRED python_state ENVIRONMENT "${GRANPROBE_PY_ENV}"
    TIMEOUT 900)
endif()
