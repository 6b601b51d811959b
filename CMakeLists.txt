cmake_minimum_required(VERSION 3.25)
project(cellrad VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(CELLRAD_BUILD_TESTS "Build the Boost.Test suites" ON)
option(CELLRAD_WERROR "Treat warnings as errors (CI builds with it on)" OFF)

# Compiler flags travel on an INTERFACE target, never on global variables.
# No fast-math flags anywhere: the NaN checks and the form-factor error bounds rely on IEEE semantics.
add_library(cellrad_flags INTERFACE)
add_library(cellrad::flags ALIAS cellrad_flags)
# -Wno-missing-field-initializers: C++20 designated initializers (`{.patch_size = L}`) leave the
# members they omit at their default member initializers, which is what every options struct
# here is for; GCC 12 warns about them anyway (fixed in GCC 14).
target_compile_options(cellrad_flags INTERFACE -Wall -Wextra -Wpedantic -Wno-missing-field-initializers
                       -ffp-contract=off)
if(CELLRAD_WERROR)
  target_compile_options(cellrad_flags INTERFACE -Werror)
endif()

# Each dependency is found by the module that uses it (meshing: CGAL, nlohmann_json; partition:
# CGAL; solver: Embree, TBB; export: VTK; app: CLI11), so a module builds without the others'.
# One library per module, one-way dependencies:
# core -> meshing -> partition -> solver -> pipeline (read..freeze) -> export -> app.
add_subdirectory(core)
add_subdirectory(meshing)
add_subdirectory(partition)
add_subdirectory(solver)
add_subdirectory(pipeline)
add_subdirectory(export)
add_subdirectory(app)
add_subdirectory(tests/support)

if(CELLRAD_BUILD_TESTS)
  find_package(Boost 1.74 REQUIRED COMPONENTS unit_test_framework)
  enable_testing()
  add_subdirectory(tests)
endif()
add_subdirectory(bench)
