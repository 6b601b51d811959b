# meshing: readers, validation and CGAL meshing of input polygons into convex patches.
find_package(CGAL REQUIRED)
find_package(nlohmann_json REQUIRED)
add_library(cellrad_meshing
  src/obj_reader.cpp
  src/off_reader.cpp
  src/ply_reader.cpp
  src/stl_reader.cpp
  src/scene_reader.cpp
  src/mesher.cpp
  src/triage.cpp
  src/scene_stats.cpp)
add_library(cellrad::meshing ALIAS cellrad_meshing)
target_include_directories(cellrad_meshing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# CGAL stays PRIVATE: no CGAL type appears in a public header.
target_link_libraries(cellrad_meshing PUBLIC cellrad::core PRIVATE CGAL::CGAL nlohmann_json::nlohmann_json)
