# Light pieces (analytic tool shapes, patterns, operation parsing) and the OpenVDB
# editing engine; the engine reuses stl2sdf's scan conversion for STL tools and for
# re-distancing.
add_library(lm_sdfedit STATIC shapes.cpp pattern.cpp operations.cpp sdfedit.cpp edit_grid.cpp)
set_target_properties(lm_sdfedit PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
set_source_files_properties(shapes.cpp pattern.cpp operations.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_link_libraries(lm_sdfedit PUBLIC lm_stl2sdf lm_sdf2stl lm_formats_vdb lm_formats lm_common
  PRIVATE Eigen3::Eigen TBB::tbb)
lm_add_tool(sdfedit lm_sdfedit)
