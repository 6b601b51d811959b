# The test-support library: data paths, scratch files, running the cellrad binary, and the
# catalog view factors shared by the suites and bench/viewfactor_ladder. Headers that use
# solver or Boost.Test types (catalog.h, scene.h) need their users to link those.
add_library(cellrad_test_support STATIC src/files.cpp src/cli.cpp)
add_library(cellrad::test_support ALIAS cellrad_test_support)
target_include_directories(cellrad_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cellrad_test_support PUBLIC cellrad::core)
set_source_files_properties(src/files.cpp PROPERTIES COMPILE_DEFINITIONS CELLRAD_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
set_source_files_properties(src/cli.cpp PROPERTIES COMPILE_DEFINITIONS CELLRAD_EXE="$<TARGET_FILE:cellrad>")
add_dependencies(cellrad_test_support cellrad)
