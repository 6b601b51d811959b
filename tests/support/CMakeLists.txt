# The test-support library: data paths, scratch files, running the cellrad binary, and the
# catalog view factors shared by the suites and bench/viewfactor_ladder. Headers that use
# solver or Boost.Test types (catalog.h, scene.h) need their users to link those.
add_library(cellrad_test_support STATIC src/files.cpp src/cli.cpp)
add_library(cellrad::test_support ALIAS cellrad_test_support)
target_include_directories(cellrad_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cellrad_test_support PUBLIC cellrad::core)
set_source_files_properties(src/files.cpp PROPERTIES COMPILE_DEFINITIONS CELLRAD_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
add_dependencies(cellrad_test_support cellrad)

# LD_PRELOAD seam that fails writes to cellrad's temporary files after N bytes (disk-full tests).
add_library(cellrad_fail_writes SHARED src/fail_writes.cpp)
target_link_libraries(cellrad_fail_writes PRIVATE ${CMAKE_DL_LIBS})
set_source_files_properties(src/cli.cpp PROPERTIES COMPILE_DEFINITIONS
  "CELLRAD_EXE=\"$<TARGET_FILE:cellrad>\";CELLRAD_FAIL_WRITES_LIB=\"$<TARGET_FILE:cellrad_fail_writes>\"")
add_dependencies(cellrad_test_support cellrad_fail_writes)
