# solver: form factors, visibility and progressive shooting on frozen arrays. No CGAL.
find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
add_library(cellrad_solver
  src/form_factor.cpp
  src/cubature_rules.cpp
  src/cubature_bound.cpp
  src/pair_form_factor.cpp
  src/view_factor_matrix.cpp
  src/closure.cpp
  src/visibility.cpp
  src/row_builder.cpp
  src/standard.cpp
  src/shooting_state.cpp
  src/blocked.cpp
  src/exact_visibility.cpp
  src/portal_masks.cpp
  src/polygon_masks.cpp
  src/octahedral_masks.cpp
  src/residual.cpp
  src/view_factor_stats.cpp
  src/grey_body.cpp
  src/shoot.cpp
  src/solve.cpp
  src/effects.cpp
  src/facing.cpp
  src/clip.cpp
  src/kernel/dispatch.cpp
  src/kernel/path_scalar.cpp
  src/kernel/path_sse2.cpp
  src/kernel/path_avx2.cpp
  src/kernel/path_avx512.cpp)
# One kernel source per CPU path (kernel/point_kernel.h, kernel/facing_kernel.h), each translation
# unit with its own instruction set; kernel/dispatch.cpp calls a path only after a runtime CPU
# check. No -mfma: nothing is fused (-ffp-contract=off on cellrad_flags), so the paths agree bitwise.
# The scalar path stays one lane: no auto-vectorisation of its classification loops either.
set_source_files_properties(src/kernel/path_scalar.cpp PROPERTIES COMPILE_OPTIONS "-fno-tree-vectorize")
set_source_files_properties(src/kernel/path_sse2.cpp PROPERTIES COMPILE_OPTIONS "-msse2")
set_source_files_properties(src/kernel/path_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
set_source_files_properties(src/kernel/path_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f")
add_library(cellrad::solver ALIAS cellrad_solver)
target_include_directories(cellrad_solver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cellrad_solver PUBLIC cellrad::partition PRIVATE embree TBB::tbb)
# Exact shadows: the occluded point-to-polygon factor and shaft culling (solver/src/shadow/).
target_sources(cellrad_solver PRIVATE src/shadow/occluded_form_factor.cpp src/shadow/occluded_area.cpp src/shadow/shaft.cpp
  src/shadow/penumbra.cpp src/shadow/convex_blockers.cpp)
