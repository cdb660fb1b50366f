# formats: every file format, read and written in one place.
# lm_formats is light (surfaces, zones, LMSH meshes); lm_formats_vdb holds the OpenVDB file code.
add_library(lm_formats STATIC stl.cpp obj.cpp surface_io.cpp zones.cpp lmsh.cpp lmsh_slices.cpp crc32.cpp fluent_msh.cpp fluent_msh_read.cpp cell_values.cpp)
target_link_libraries(lm_formats PUBLIC lm_common ZLIB::ZLIB)

add_library(lm_formats_vdb STATIC vdb_file.cpp vdb_validate.cpp)
target_link_libraries(lm_formats_vdb PUBLIC lm_formats OpenVDB::openvdb TBB::tbb)

# VTK's XML writer for meshes (.vtu), kept apart so only the tools that write pictures link VTK.
add_library(lm_formats_vtk STATIC vtk_mesh.cpp)
target_link_libraries(lm_formats_vtk PUBLIC lm_formats PRIVATE VTK::CommonCore VTK::CommonDataModel
  VTK::CommonExecutionModel VTK::CommonMisc VTK::IOXML)

# PNG pictures (RgbImage -> PNG bytes) through VTK's image path, kept apart so only picture tools link VTK.
add_library(lm_formats_png STATIC png_image.cpp)
target_link_libraries(lm_formats_png PUBLIC lm_common PRIVATE VTK::CommonCore VTK::CommonDataModel VTK::IOImage)
