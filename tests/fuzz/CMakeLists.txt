# libFuzzer targets, one per reader (configure with clang and -DCELLRAD_FUZZ=ON; scripts/fuzz.sh
# does both). The project's libraries are built with the same sanitizers through CMAKE_CXX_FLAGS
# (-fsanitize=fuzzer-no-link,address,undefined), set by the script on this separate build tree.
foreach(reader obj off ply stl json)
  add_executable(fuzz_${reader} fuzz_${reader}.cpp)
  target_link_libraries(fuzz_${reader} PRIVATE cellrad::meshing)
  target_link_options(fuzz_${reader} PRIVATE -fsanitize=fuzzer)
endforeach()

# The command line: the CLI library (app/) parsed with every validator (fuzz_cli.cpp).
add_executable(fuzz_cli fuzz_cli.cpp)
target_link_libraries(fuzz_cli PRIVATE cellrad_cli)
target_link_options(fuzz_cli PRIVATE -fsanitize=fuzzer)
