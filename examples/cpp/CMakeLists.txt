# A research code using the installed granprobe package (docs/api.md):
#   cmake -S examples/cpp -B build-example -DCMAKE_PREFIX_PATH=<prefix>
#   cmake --build build-example && build-example/probe_one state.h5
cmake_minimum_required(VERSION 3.20)
project(granprobe_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)  # the public headers need C++17 only
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(granprobe 0.1 CONFIG REQUIRED)
message(STATUS "granprobe_VERSION ${granprobe_VERSION}")

add_executable(probe_one probe_one.cpp)
target_link_libraries(probe_one PRIVATE granprobe::granprobe)  # libgranprobe.so
# The same program against the static library (its dependencies come through the package).
add_executable(probe_one_static probe_one.cpp)
target_link_libraries(probe_one_static PRIVATE granprobe::granprobe_static)
