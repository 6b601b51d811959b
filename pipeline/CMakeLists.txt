# pipeline: the forward pass read -> convex pieces -> clip -> mesh -> freeze (prepare.h). The
# one place where meshing and partition meet, so neither knows the other's job.
find_package(TBB REQUIRED)
add_library(cellrad_pipeline src/prepare.cpp src/accuracy.cpp src/refine.cpp src/refine_reference.cpp)
add_library(cellrad::pipeline ALIAS cellrad_pipeline)
target_include_directories(cellrad_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cellrad_pipeline PUBLIC cellrad::partition cellrad::solver PRIVATE TBB::tbb)
