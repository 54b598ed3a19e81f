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

nanobind_add_module(_core_ext NB_STATIC
  homotopy/_core/basis.cpp
  homotopy/_core/module.cpp
  homotopy/_core/program.cpp
  homotopy/_core/track.cpp)
target_link_libraries(_core_ext PRIVATE Threads::Threads)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  # portable optimisation only: no -march, no fast-math (IEEE semantics are relied on)
  # -ffp-contract=off: every lane of a vector loop rounds like a scalar path (results do not
  # depend on the lane, thread or batch that tracked a path)
  target_compile_options(_core_ext PRIVATE -O3 -ffp-contract=off -Wall -Wextra ${HC_EXTRA_FLAGS})
endif()
install(TARGETS _core_ext LIBRARY DESTINATION homotopy)
