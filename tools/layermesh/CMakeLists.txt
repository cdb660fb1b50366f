# The front and the columns (light: layers.cpp), the node optimiser, cell merging and the cavities'
# tetrahedra (light; tetgen_fill.cpp the one file with tetgen.h, whose REAL macro must stay out of
# unity batches), and the field-driven tool logic (OpenVDB), unity-built as one heavy unit. Cells are
# judged with meshcheck's metrics.
add_library(lm_layermesh STATIC layers.cpp node_optimiser.cpp cell_merging.cpp cavity_fill.cpp tetgen_fill.cpp
  layermesh.cpp)
set_target_properties(lm_layermesh PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
set_source_files_properties(layers.cpp node_optimiser.cpp cell_merging.cpp cavity_fill.cpp tetgen_fill.cpp
  PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_link_libraries(lm_layermesh PUBLIC lm_meshcheck lm_formats_vdb lm_formats lm_common PRIVATE TBB::tbb
  TetGen::tetgen)
lm_add_tool(layermesh lm_layermesh)
