# The quality metrics of OpenFOAM's checkMesh and of FLUENT (METRICS.md), and the meshcheck tool. Light: no
# OpenVDB; CGAL only inside surface_distance.cpp (the wall-to-STL distance) and self_intersection.cpp
# (whether the boundary crosses itself), each behind a light header.
# Those files are an object library of their own because CGAL::CGAL's usage requirements (-frounding-math,
# CGAL_USE_GMPXX) would otherwise reach every file of lm_meshcheck, metrics.cpp's bit-for-bit OpenFOAM
# arithmetic included. Its objects are part of liblm_meshcheck.a.
add_library(lm_meshcheck_cgal OBJECT surface_distance.cpp self_intersection.cpp)
target_link_libraries(lm_meshcheck_cgal PRIVATE lm_formats lm_common CGAL::CGAL TBB::tbb)
add_library(lm_meshcheck STATIC metrics.cpp meshcheck.cpp)
target_link_libraries(lm_meshcheck PUBLIC lm_formats_vtk lm_formats lm_common
  PRIVATE lm_meshcheck_cgal TBB::tbb)
lm_add_tool(meshcheck lm_meshcheck)
