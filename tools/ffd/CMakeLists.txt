# The Bernstein lattice (light), the deformation of surfaces and of fields (the
# latter on sdfedit's block engine).
add_library(lm_ffd STATIC lattice.cpp ffd.cpp deform_field.cpp)
set_target_properties(lm_ffd PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
set_source_files_properties(lattice.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_link_libraries(lm_ffd PUBLIC lm_sdfedit lm_formats_vdb lm_formats lm_common PRIVATE TBB::tbb)
lm_add_tool(ffd lm_ffd)
