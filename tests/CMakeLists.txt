# One Boost.Test executable per module.
function(cellrad_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} Boost::unit_test_framework cellrad::flags)
  target_compile_definitions(${name} PRIVATE BOOST_TEST_DYN_LINK
    CELLRAD_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  add_test(NAME ${name} COMMAND ${name})
endfunction()

cellrad_test(test_meshing SOURCES meshing/test_meshing.cpp meshing/test_hard_cases.cpp LIBS cellrad::meshing)
# OpenMesh is the reference the OFF/PLY/STL readers are compared with on well-formed files.
find_package(OpenMesh QUIET)
if(TARGET OpenMeshCore)
  target_sources(test_meshing PRIVATE meshing/test_openmesh_agreement.cpp)
  target_link_libraries(test_meshing PRIVATE OpenMeshCore)
endif()
cellrad_test(test_partition SOURCES partition/test_partition.cpp LIBS cellrad::partition cellrad::solver)
cellrad_test(test_solver SOURCES solver/test_solver.cpp solver/test_viewfactors.cpp LIBS cellrad::solver)
target_sources(test_solver PRIVATE solver/test_view_factor_stats.cpp)
cellrad_test(test_export SOURCES export/test_export.cpp LIBS cellrad::export VTK::IOXML VTK::CommonDataModel)
cellrad_test(test_app SOURCES app/test_cli.cpp app/test_hard_cases_cli.cpp LIBS nlohmann_json::nlohmann_json VTK::IOXML VTK::CommonDataModel)
target_compile_definitions(test_app PRIVATE CELLRAD_EXE="$<TARGET_FILE:cellrad>")
add_dependencies(test_app cellrad)

option(CELLRAD_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang; see scripts/fuzz.sh)" OFF)
if(CELLRAD_FUZZ)
  add_subdirectory(fuzz)
endif()
