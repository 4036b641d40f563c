# ctest install_consumer (issue 16, docs/api.md): installs the build tree into a temporary
# prefix, checks that only the public headers are installed, configures, builds and runs the
# consumer project examples/cpp against the package (shared and static library), and checks
# that the package's granprobe_VERSION is what `granprobe --version` prints; with -DPYTHON=
# (the module was built), that the installed Python package imports from the prefix.
# cmake -DBUILD_DIR=… -DSOURCE_DIR=… -DWORK_DIR=… -P install_consumer_test.cmake
foreach(v BUILD_DIR SOURCE_DIR WORK_DIR)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "install_consumer: -D${v}= is required")
  endif()
endforeach()
file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "install_consumer: ${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(run_out "${out}" PARENT_SCOPE)
endfunction()

run("cmake --install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
foreach(f include/granprobe/granprobe.h include/granprobe/version.h lib/libgranprobe.a lib/libgranprobe.so
    lib/cmake/granprobe/granprobeConfig.cmake lib/cmake/granprobe/granprobeConfigVersion.cmake bin/granprobe)
  if(NOT EXISTS ${prefix}/${f})
    message(FATAL_ERROR "install_consumer: ${f} is not installed")
  endif()
endforeach()
file(GLOB_RECURSE headers RELATIVE ${prefix}/include ${prefix}/include/*)
foreach(h ${headers})
  if(NOT h MATCHES "^granprobe/[a-z_]+\\.h$")
    message(FATAL_ERROR "install_consumer: an internal header is installed: ${h}")
  endif()
endforeach()
list(LENGTH headers n_headers)
message(STATUS "install_consumer: ${n_headers} public headers installed")

run("configure the example" ${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples/cpp -B ${WORK_DIR}/example
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${prefix})
string(REGEX MATCH "granprobe_VERSION ([0-9.]+)" _ "${run_out}")
set(package_version ${CMAKE_MATCH_1})
run("granprobe --version" ${prefix}/bin/granprobe --version)
string(STRIP "${run_out}" cli_version)
if(NOT package_version OR NOT cli_version STREQUAL package_version)
  message(FATAL_ERROR "install_consumer: granprobe_VERSION '${package_version}' != granprobe --version '${cli_version}'")
endif()
message(STATUS "install_consumer: granprobe_VERSION ${package_version} = granprobe --version")
run("build the example" ${CMAKE_COMMAND} --build ${WORK_DIR}/example)

# A small packing made with the installed CLI.
run("granprobe assemble" ${prefix}/bin/granprobe assemble -o ${WORK_DIR}/state.h5 --n 200 --kappa 1e3 --seed 3 --quiet)
foreach(exe probe_one probe_one_static)
  run("${exe}" ${WORK_DIR}/example/${exe} ${WORK_DIR}/state.h5)
  message(STATUS "${exe}:\n${run_out}")
  foreach(expect "moduli: ok" "probe: 1 directions, 3 records, 0 failed")
    string(FIND "${run_out}" "${expect}" at)
    if(at LESS 0)
      message(FATAL_ERROR "install_consumer: ${exe} did not print '${expect}'")
    endif()
  endforeach()
endforeach()
if(DEFINED PYTHON)
  file(WRITE ${WORK_DIR}/import.py "import granprobe as gp\n"
    "print(gp.__version__, gp.__file__, gp.moduli(gp.State.load('${WORK_DIR}/state.h5'))['status'])\n")
  run("import the installed module" ${CMAKE_COMMAND} -E env PYTHONPATH=${prefix}/lib/python3/dist-packages
      ${PYTHON} ${WORK_DIR}/import.py)
  string(STRIP "${run_out}" py_out)
  if(NOT py_out MATCHES "^${cli_version} ${prefix}/lib/python3/dist-packages/granprobe/__init__.py ok$")
    message(FATAL_ERROR "install_consumer: the installed module says '${py_out}'")
  endif()
  message(STATUS "install_consumer: python: ${py_out}")
endif()
# Bad input is exit code 2 with a message, not a crash.
execute_process(COMMAND ${WORK_DIR}/example/probe_one ${WORK_DIR}/missing.h5 RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 2 OR NOT err MATCHES "missing.h5")
  message(FATAL_ERROR "install_consumer: a missing state gave ${rc}: ${err}")
endif()
