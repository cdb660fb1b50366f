# The quality metrics of OpenFOAM's checkMesh and of FLUENT (METRICS.md), light: no OpenVDB.
add_library(lm_meshcheck STATIC metrics.cpp)
target_link_libraries(lm_meshcheck PUBLIC lm_formats lm_common PRIVATE TBB::tbb)
