find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(TBB REQUIRED)
# The subcommands as a library, so the CLI fuzz target (tests/fuzz/fuzz_cli.cpp) parses the very
# command line the executable does; main.cpp only runs it.
add_library(cellrad_cli STATIC commands.cpp scene_options.cpp progress.cpp solve_command.cpp check_command.cpp bench_command.cpp
            viewfactors_command.cpp render_command.cpp sweep_command.cpp)
target_include_directories(cellrad_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cellrad_cli PUBLIC cellrad::pipeline cellrad::export nlohmann_json::nlohmann_json CLI11::CLI11 TBB::tbb)
# One version, the project's: --version and the provenance in every .vtp.
target_compile_definitions(cellrad_cli PUBLIC CELLRAD_VERSION="${PROJECT_VERSION}")
add_executable(cellrad main.cpp)
target_link_libraries(cellrad PRIVATE cellrad_cli)
