# The quality metrics of OpenFOAM's checkMesh and of FLUENT (METRICS.md), and the meshcheck tool. Light: no OpenVDB.
add_library(lm_meshcheck STATIC metrics.cpp meshcheck.cpp)
target_link_libraries(lm_meshcheck PUBLIC lm_formats_vtk lm_formats lm_common PRIVATE TBB::tbb)
lm_add_tool(meshcheck lm_meshcheck)
