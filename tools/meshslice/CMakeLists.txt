add_library(lm_meshslice STATIC meshslice.cpp)
target_link_libraries(lm_meshslice PUBLIC lm_formats_png lm_formats lm_common)
lm_add_tool(meshslice lm_meshslice)
