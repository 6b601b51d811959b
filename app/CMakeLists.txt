add_executable(cellrad main.cpp scene_options.cpp solve_command.cpp check_command.cpp bench_command.cpp viewfactors_command.cpp)
target_link_libraries(cellrad PRIVATE cellrad::pipeline cellrad::export nlohmann_json::nlohmann_json CLI11::CLI11 TBB::tbb)
