# Benchmarks that build with everything else (and so in CI); run them by hand.
find_package(TBB REQUIRED)
add_executable(viewfactor_ladder viewfactor_ladder.cpp)
target_link_libraries(viewfactor_ladder PRIVATE cellrad::pipeline cellrad::test_support cellrad::flags TBB::tbb)

# Google Benchmark suite of the solver kernels (form factors, rays), when the library is there.
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(bench_kernels kernels.cpp)
  target_link_libraries(bench_kernels PRIVATE cellrad::pipeline cellrad::test_support cellrad::flags benchmark::benchmark)
else()
  message(STATUS "Google Benchmark not found: bench_kernels not built (apt-get install libbenchmark-dev)")
endif()

# The nested graded ladder for the Cornell box reference (docs/accuracy.md); run it by hand.
add_executable(nested_ladder nested_ladder.cpp)
target_link_libraries(nested_ladder PRIVATE cellrad::pipeline cellrad::flags)

# The receiver's centroid rule against the area-averaged rule, dense, per mesh (docs/accuracy.md).
add_executable(receiver_rule receiver_rule.cpp)
target_link_libraries(receiver_rule PRIVATE cellrad::pipeline cellrad::flags)
