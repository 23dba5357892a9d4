cmake_minimum_required(VERSION 3.25)
project(drape VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Everything but the dispatched kernels (core/CMakeLists.txt) is built for the oldest CPU Drape
# runs on, so one build (and one add-on zip) runs on any x86-64-v2 machine and takes the best
# kernels each CPU has at run time. DRAPE_ARCH=native is for comparisons in benchmarks only.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(DRAPE_ARCH_DEFAULT x86-64-v2)
endif()
set(DRAPE_ARCH "${DRAPE_ARCH_DEFAULT}" CACHE STRING "value passed to -march (empty: compiler default)")
option(DRAPE_BUILD_TESTS "build the GoogleTest suite" ON)
option(DRAPE_BUILD_BENCHMARKS "build the Google Benchmark micro-benchmarks" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json REQUIRED)
# Through pkg-config: Debian's OpenImageIO CMake package insists on its command-line tools.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OpenImageIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(Threads REQUIRED)
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

add_subdirectory(core)
add_subdirectory(bindings)
if(DRAPE_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(DRAPE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()
