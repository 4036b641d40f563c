# The Python module `granprobe` (issue 16, docs/api.md): the package python/granprobe (pure
# Python: argument checks, tables as NumPy structured arrays or pandas) over the extension
# granprobe._core (pybind11, src bindings in python/src), built against Debian's python3 (the
# Python3 found at the top level) and linked with the static library, so that it needs no
# libgranprobe.so at run time. The build tree's copy is importable with
# PYTHONPATH=<build>/python; `cmake --install` puts it under <prefix>/lib/python3/dist-packages.
find_package(pybind11 2.6 CONFIG REQUIRED)
pybind11_add_module(granprobe_python NO_EXTRAS ${CMAKE_CURRENT_SOURCE_DIR}/src/module.cpp)
set_target_properties(granprobe_python PROPERTIES OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/granprobe CXX_VISIBILITY_PRESET hidden)
target_link_libraries(granprobe_python PRIVATE granprobe_lib)

file(GLOB GRANPROBE_PY_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/granprobe/*.py)
set(GRANPROBE_PY_COPIES "")
foreach(f ${GRANPROBE_PY_FILES})
  get_filename_component(name ${f} NAME)
  add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/granprobe/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${f} ${CMAKE_CURRENT_BINARY_DIR}/granprobe/${name}
    DEPENDS ${f})
  list(APPEND GRANPROBE_PY_COPIES ${CMAKE_CURRENT_BINARY_DIR}/granprobe/${name})
endforeach()
add_custom_target(granprobe_python_files ALL DEPENDS ${GRANPROBE_PY_COPIES})
add_dependencies(granprobe_python granprobe_python_files)

set(GRANPROBE_PYTHON_INSTALL_DIR lib/python3/dist-packages CACHE STRING
  "where `cmake --install` puts the Python package (relative to the prefix)")
install(TARGETS granprobe_python LIBRARY DESTINATION ${GRANPROBE_PYTHON_INSTALL_DIR}/granprobe)
install(FILES ${GRANPROBE_PY_FILES} DESTINATION ${GRANPROBE_PYTHON_INSTALL_DIR}/granprobe)
