# Light pieces (analytic tool shapes, patterns) and the OpenVDB editing engine.
add_library(lm_sdfedit STATIC shapes.cpp pattern.cpp)
target_link_libraries(lm_sdfedit PUBLIC lm_formats lm_common PRIVATE Eigen3::Eigen)
