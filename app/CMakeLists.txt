find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(TBB REQUIRED)
add_executable(cellrad main.cpp scene_options.cpp progress.cpp solve_command.cpp check_command.cpp bench_command.cpp viewfactors_command.cpp render_command.cpp)
target_link_libraries(cellrad PRIVATE cellrad::pipeline cellrad::export nlohmann_json::nlohmann_json CLI11::CLI11 TBB::tbb)
# One version, the project's: --version and the provenance in every .vtp.
target_compile_definitions(cellrad PRIVATE CELLRAD_VERSION="${PROJECT_VERSION}")
