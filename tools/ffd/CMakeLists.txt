# The Bernstein lattice (light) and the deformation of fields and surfaces.
add_library(lm_ffd STATIC lattice.cpp)
target_link_libraries(lm_ffd PUBLIC lm_common)
