cmake_minimum_required(VERSION 3.25)
project(cellrad VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(CELLRAD_BUILD_TESTS "Build the Boost.Test suites" ON)

# Compiler flags travel on an INTERFACE target, never on global variables.
# No fast-math flags anywhere: the NaN checks and the form-factor error bounds rely on IEEE semantics.
add_library(cellrad_flags INTERFACE)
add_library(cellrad::flags ALIAS cellrad_flags)
target_compile_options(cellrad_flags INTERFACE -Wall -Wextra -Wpedantic -ffp-contract=off)

find_package(CGAL REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOXML)

# One library per module, one-way dependencies: meshing -> partition -> solver -> export -> app.
add_subdirectory(meshing)
add_subdirectory(partition)
add_subdirectory(solver)
add_subdirectory(export)
add_subdirectory(app)

if(CELLRAD_BUILD_TESTS)
  find_package(Boost 1.74 REQUIRED COMPONENTS unit_test_framework)
  enable_testing()
  add_subdirectory(tests)
endif()
add_subdirectory(bench)
