# core: the domain-free base every module may use (Expected/Status/Error, Vec3, hashing,
# compensated sums, CHECK/DCHECK, the tolerances shared by more than one module). Headers only,
# no third-party dependency.
add_library(cellrad_core INTERFACE)
add_library(cellrad::core ALIAS cellrad_core)
target_include_directories(cellrad_core INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cellrad_core INTERFACE cellrad::flags)
