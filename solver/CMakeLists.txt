# solver: form factors, visibility and progressive shooting on frozen arrays. No CGAL.
find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
add_library(cellrad_solver
  src/form_factor.cpp
  src/area_form_factor.cpp
  src/visibility.cpp
  src/progressive.cpp
  src/blocked.cpp
  src/residual.cpp
  src/view_factor_stats.cpp
  src/shoot.cpp
  src/form_factor_avx2.cpp
  src/form_factor_avx512.cpp
  src/facing.cpp
  src/facing_avx2.cpp)
# The SIMD kernels are compiled for AVX2 + FMA and for AVX-512F, and only called after a runtime
# CPU check.
set_source_files_properties(src/form_factor_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(src/form_factor_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f")
# The receiver classification: AVX2 without FMA, so it rounds exactly like the portable build.
set_source_files_properties(src/facing_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
find_library(SLEEF_LIBRARY sleef REQUIRED)
find_path(SLEEF_INCLUDE_DIR sleef.h PATH_SUFFIXES x86_64-linux-gnu REQUIRED)
target_include_directories(cellrad_solver PRIVATE ${SLEEF_INCLUDE_DIR})
add_library(cellrad::solver ALIAS cellrad_solver)
target_include_directories(cellrad_solver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cellrad_solver PUBLIC cellrad::partition PRIVATE embree TBB::tbb ${SLEEF_LIBRARY})
target_sources(cellrad_solver PRIVATE src/shadow/occluded_form_factor.cpp src/shadow/occluded_area.cpp src/shadow/shaft.cpp)
