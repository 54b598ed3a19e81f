# The compiled tracking core of homotopy: one nanobind module, homotopy._core_ext,
# built from homotopy/_core/ by scikit-build-core during `pip install`.
cmake_minimum_required(VERSION 3.18...3.31)
project(relori_core LANGUAGES NONE)

include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
  message(FATAL_ERROR
    "relori needs a C++17 compiler to build its tracking core (homotopy._core_ext): "
    "install one (Debian/Ubuntu: apt-get install g++; macOS: xcode-select --install; "
    "Windows: Visual Studio Build Tools) or point CXX at it, then run pip install again.")
endif()
enable_language(CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(Threads REQUIRED)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

set(HC_SOURCES
  homotopy/_core/amp.cpp
  homotopy/_core/amp_module.cpp
  homotopy/_core/basis.cpp
  homotopy/_core/certify.cpp
  homotopy/_core/endgame.cpp
  homotopy/_core/fivepoint.cpp
  homotopy/_core/module.cpp
  homotopy/_core/program.cpp
  homotopy/_core/start.cpp
  homotopy/_core/track.cpp)

# hc_module(name isa [flags...]): the extension from the same sources for one instruction set.
# -ffp-contract=off: every lane of a vector loop rounds like a scalar path, and both builds
# compute the same operations in the same order, so results do not depend on the lane,
# thread, batch or build that tracked a path.
function(hc_module name isa)
  nanobind_add_module(${name} NB_STATIC NB_DOMAIN ${name} ${HC_SOURCES})
  target_compile_definitions(${name} PRIVATE HC_MODULE=${name} HC_ISA="${isa}")
  target_link_libraries(${name} PRIVATE Threads::Threads)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    # portable optimisation only: no fast-math (IEEE semantics are relied on)
    target_compile_options(${name} PRIVATE -O3 -ffp-contract=off -Wall -Wextra ${ARGN} ${HC_EXTRA_FLAGS})
  endif()
  install(TARGETS ${name} LIBRARY DESTINATION homotopy)
endfunction()

hc_module(_core_ext baseline)
# x86-64 CPUs with AVX2 (almost all since 2013) get a build with 256-bit vectors; the
# tracker picks it at import time when the CPU supports it (homotopy/tracker.py)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang"
   AND NOT HC_NO_AVX2)
  hc_module(_core_ext_avx2 avx2 -mavx2)
endif()
