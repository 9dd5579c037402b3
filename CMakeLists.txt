cmake_minimum_required(VERSION 3.18...3.31)
project(spectralpose LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

# Debian ships OpenMesh without a version file: never ask for a version here.
find_package(OpenMesh CONFIG QUIET)
if(NOT OpenMesh_FOUND)
  message(FATAL_ERROR
    "OpenMesh was not found. spectralpose's C++ core needs OpenMesh's development files.\n"
    "  Debian/Ubuntu:  sudo apt-get install libopenmesh-dev\n"
    "  elsewhere:      build OpenMesh and pass -DOpenMesh_DIR=<prefix>/share/OpenMesh/cmake\n"
    "The README's setup commands (scripts/demo, scripts/test) install it when run as root.")
endif()

# The kernels: plain C++17 + OpenMesh, no Python.
add_library(spectralpose_kernels STATIC
  cpp/src/topology.cpp
  cpp/src/halfedges.cpp
  cpp/src/isocontour.cpp
  cpp/src/shrink.cpp
  cpp/src/reeb.cpp)
target_include_directories(spectralpose_kernels PUBLIC cpp/include)
find_package(Threads REQUIRED)  # shrinking traces the vertices of a round in parallel
target_link_libraries(spectralpose_kernels PUBLIC OpenMeshCore Threads::Threads)
set_target_properties(spectralpose_kernels PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(spectralpose_kernels PRIVATE -Wall -Wextra)
endif()

pybind11_add_module(_core MODULE cpp/bindings/module.cpp)
target_link_libraries(_core PRIVATE spectralpose_kernels)
target_compile_definitions(_core PRIVATE SPECTRALPOSE_VERSION="${SKBUILD_PROJECT_VERSION}")
install(TARGETS _core LIBRARY DESTINATION spectralpose)

# AddressSanitizer + UndefinedBehaviorSanitizer build of the kernels and _core
# (scripts/test-sanitize: its own build folder and virtualenv, libasan preloaded into Python).
# Any UB report aborts (no recovery), so a finding fails the tests.
option(SPECTRALPOSE_SANITIZE "Build _core with -fsanitize=address,undefined" OFF)
if(SPECTRALPOSE_SANITIZE)
  set(SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined
      -fno-omit-frame-pointer -g)
  foreach(target spectralpose_kernels _core)
    target_compile_options(${target} PRIVATE ${SANITIZE_FLAGS})
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endforeach()
endif()
