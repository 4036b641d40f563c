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

# The library as a package (issue 16, docs/api.md). Not in sanitizer builds (no shared
# library, no Python module there: docs/reliability.md).
if(NOT GRANPROBE_SANITIZE)
  add_test(NAME install_consumer COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
    -P ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer_test.cmake)
  set_tests_properties(install_consumer PROPERTIES TIMEOUT 900)
endif()
