# Every dependency of levelmesh, found once. Order matters (DEPENDENCIES.md, quirks 1-5).
if(CMAKE_CXX_STANDARD GREATER_EQUAL 20)
  add_compile_definitions(__TBB_USE_CONSTRAINTS=0)  # oneTBB 2021.8 concepts reject OpenVDB 10 reduce bodies
endif()

find_package(TBB 2021 CONFIG REQUIRED COMPONENTS tbb)  # first: OpenVDB's FindTBB clashes with VTK's otherwise
list(APPEND CMAKE_MODULE_PATH "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB")
find_package(OpenVDB 10 REQUIRED)                      # OpenVDB::openvdb
set(BUILD_SHARED_LIBS OFF)                             # FindOpenVDB leaks BUILD_SHARED_LIBS=ON

find_package(CGAL 5.5 REQUIRED)                        # CGAL::CGAL (header-only)
include(CGAL_TBB_support)                              # CGAL::TBB_support
find_package(embree 3 REQUIRED)                        # target `embree`
find_package(MPI REQUIRED COMPONENTS C)                # MPI::MPI_C
add_compile_definitions(OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)  # C API only: tetgen.h's REAL breaks mpicxx
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonDataModel CommonExecutionModel CommonMisc IOXML IOImage ImagingCore
  FiltersCore FiltersSources RenderingCore RenderingOpenGL2)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CLI11 2 CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)

find_path(TETGEN_INCLUDE_DIR tetgen.h REQUIRED)        # TetGen ships no CMake config
find_library(TETGEN_LIBRARY NAMES tet REQUIRED)
add_library(TetGen::tetgen UNKNOWN IMPORTED)
set_target_properties(TetGen::tetgen PROPERTIES IMPORTED_LOCATION "${TETGEN_LIBRARY}"
  INTERFACE_INCLUDE_DIRECTORIES "${TETGEN_INCLUDE_DIR}" INTERFACE_COMPILE_DEFINITIONS TETLIBRARY)

message(STATUS "levelmesh dependencies: OpenVDB ${OpenVDB_VERSION}, CGAL ${CGAL_VERSION}, "
  "embree ${embree_VERSION}, VTK ${VTK_VERSION}, MPI ${MPI_C_VERSION}, TBB ${TBB_VERSION}, "
  "TetGen ${TETGEN_LIBRARY}")
