add_library(lm_rsfit STATIC rsfit.cpp)
target_link_libraries(lm_rsfit PUBLIC lm_formats_png lm_common PRIVATE Eigen3::Eigen)
lm_add_tool(rsfit lm_rsfit)
