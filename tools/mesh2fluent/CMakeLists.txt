add_library(lm_mesh2fluent STATIC mesh2fluent.cpp)
target_link_libraries(lm_mesh2fluent PUBLIC lm_formats lm_common)
lm_add_tool(mesh2fluent lm_mesh2fluent)
