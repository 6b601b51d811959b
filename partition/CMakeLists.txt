# partition: freezes meshed patches into flat structure-of-arrays doubles, per cell.
find_package(CGAL REQUIRED)
add_library(cellrad_partition
  src/freeze.cpp
  src/grid.cpp
  src/clip.cpp)
add_library(cellrad::partition ALIAS cellrad_partition)
target_include_directories(cellrad_partition PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cellrad_partition PUBLIC cellrad::meshing PRIVATE CGAL::CGAL)
