add_library(lm_stl2sdf STATIC stl2sdf.cpp mesh_to_sdf.cpp band_distance.cpp parity_sign.cpp
  check_input.cpp)
# One unity unit for the OpenVDB files; the CGAL file compiles on its own (it is
# the slowest unit and shares no headers with the rest).
set_target_properties(lm_stl2sdf PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
set_source_files_properties(check_input.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_link_libraries(lm_stl2sdf PUBLIC lm_formats_vdb lm_common PRIVATE CGAL::CGAL TBB::tbb)
lm_add_tool(stl2sdf lm_stl2sdf)
