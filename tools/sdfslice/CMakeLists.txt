add_library(lm_sdfslice STATIC sdfslice.cpp)
target_link_libraries(lm_sdfslice PUBLIC lm_formats_png lm_formats_vdb lm_common)
lm_add_tool(sdfslice lm_sdfslice)
