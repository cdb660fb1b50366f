add_library(lm_sdf2stl STATIC sdf2stl.cpp)
target_link_libraries(lm_sdf2stl PUBLIC lm_formats_vdb lm_common)
lm_add_tool(sdf2stl lm_sdf2stl)
