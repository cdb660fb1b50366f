# The octree (light: codes, balance, conformal faces) and the field-driven tool
# logic (OpenVDB), unity-built as one heavy unit.
add_library(lm_octmesh STATIC octree.cpp conformal_mesh.cpp distributed.cpp octmesh_options.cpp octmesh.cpp)
set_target_properties(lm_octmesh PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
set_source_files_properties(octree.cpp conformal_mesh.cpp distributed.cpp octmesh_options.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_link_libraries(lm_octmesh PUBLIC lm_formats_vdb lm_formats_vtk lm_formats lm_parallel lm_common PRIVATE TBB::tbb)
lm_add_tool(octmesh lm_octmesh)
