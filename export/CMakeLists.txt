# export: every file cellrad writes (VTK XML PolyData for ParaView, the view-factor CSV/NPY/MTX/NPZ,
# the JSON reports), each written atomically. VTK is private to this module: nothing else needs
# its headers. GLOBAL, because a static library's private links still reach the app's link line
# (and the tests that read .vtp files back link VTK themselves).
find_package(nlohmann_json REQUIRED)
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOXML IOImage GLOBAL)
add_library(cellrad_export
  src/poly_data.cpp
  src/vtk_writer.cpp
  src/solve_vtp.cpp
  src/tone_map.cpp
  src/face_table.cpp
  src/render.cpp
  src/paraview_script.cpp
  src/matrix_writer.cpp
  src/atomic_file.cpp
  src/pvd_writer.cpp)
add_library(cellrad::export ALIAS cellrad_export)
target_include_directories(cellrad_export PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cellrad_export PUBLIC cellrad::solver PRIVATE nlohmann_json::nlohmann_json VTK::CommonCore VTK::CommonDataModel VTK::IOXML VTK::IOImage)
