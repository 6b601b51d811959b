find_package(nlohmann_json REQUIRED)
# One Boost.Test executable per module.
# SPLIT_SLOW: the Boost.Test cases labelled "slow" (convergence studies, a minute or more each)
# run as their own ctest entry NAME_slow with the ctest label `slow`: `ctest -L slow` runs only
# them, `ctest -LE slow` skips them; the README's test command (and so CI) runs everything.
function(cellrad_test name)
  cmake_parse_arguments(T "SPLIT_SLOW" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} cellrad::test_support Boost::unit_test_framework cellrad::flags)
  target_compile_definitions(${name} PRIVATE BOOST_TEST_DYN_LINK)
  if(T_SPLIT_SLOW)
    add_test(NAME ${name} COMMAND ${name} --run_test=!@slow)
    add_test(NAME ${name}_slow COMMAND ${name} --run_test=@slow)
    set_tests_properties(${name}_slow PROPERTIES LABELS slow)
  else()
    add_test(NAME ${name} COMMAND ${name})
  endif()
endfunction()

cellrad_test(test_meshing SOURCES meshing/test_meshing.cpp meshing/test_hard_cases.cpp LIBS cellrad::meshing)
# OpenMesh is the reference the OFF/PLY/STL readers are compared with on well-formed files.
find_package(OpenMesh QUIET)
if(TARGET OpenMeshCore)
  target_sources(test_meshing PRIVATE meshing/test_openmesh_agreement.cpp)
  target_link_libraries(test_meshing PRIVATE OpenMeshCore)
endif()
cellrad_test(test_partition SOURCES partition/test_partition.cpp LIBS cellrad::partition)
cellrad_test(test_pipeline SOURCES pipeline/test_pipeline.cpp pipeline/test_accuracy.cpp pipeline/test_refine.cpp
  LIBS cellrad::pipeline TBB::tbb)
cellrad_test(test_solver SPLIT_SLOW SOURCES solver/test_solver.cpp solver/test_viewfactors.cpp solver/test_kernel_paths.cpp
  LIBS cellrad::pipeline)
target_sources(test_solver PRIVATE solver/test_view_factor_stats.cpp solver/test_grey_body.cpp solver/test_cubature_bound.cpp
  solver/test_polygon_masks.cpp)
# test_kernel_paths.cpp calls each CPU path's entries directly (solver/src/kernel/dispatch.h).
target_include_directories(test_solver PRIVATE ${PROJECT_SOURCE_DIR}/solver/src)
# The solver suite (its fast cases) once more per forced CPU path; a path this CPU lacks exits 77
# (skipped). The slow studies run once, on the default path (test_solver_slow).
foreach(path scalar sse2 avx2 avx512)
  add_test(NAME test_solver_path_${path} COMMAND test_solver --run_test=!@slow)
  set_tests_properties(test_solver_path_${path} PROPERTIES ENVIRONMENT CELLRAD_CPU_PATH=${path} SKIP_RETURN_CODE 77
                       LABELS cpu_paths)
endforeach()
cellrad_test(test_export SOURCES export/test_export.cpp export/test_solve_vtp.cpp
  LIBS cellrad::pipeline cellrad::export nlohmann_json::nlohmann_json VTK::IOXML VTK::IOImage VTK::CommonDataModel)
cellrad_test(test_app SOURCES app/test_cli.cpp app/test_hard_cases_cli.cpp app/test_output_safety.cpp app/test_solve_outputs.cpp
  app/test_progress_cli.cpp app/test_accuracy_cli.cpp LIBS nlohmann_json::nlohmann_json VTK::IOXML VTK::IOImage VTK::CommonDataModel)
add_dependencies(test_app cellrad)

option(CELLRAD_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang; see scripts/fuzz.sh)" OFF)
if(CELLRAD_FUZZ)
  add_subdirectory(fuzz)
endif()
target_sources(test_solver PRIVATE solver/test_shadows.cpp solver/test_exact_shadows_solve.cpp solver/test_effects.cpp)
# The dense reference solve of the exact-shadow system (Eigen, header-only, this suite only).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
target_sources(test_solver PRIVATE solver/test_exact_shadows_system.cpp)
target_link_libraries(test_solver PRIVATE Eigen3::Eigen)

# Includes go one way and third-party headers stay in their module (docs/architecture.md).
add_test(NAME layering COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_layering.sh)
