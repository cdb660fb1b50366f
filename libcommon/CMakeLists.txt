# libcommon: what every tool shares (the tool contract, errors, logging, atomic
# output, provenance, SHA-256, Morton keys). Light: no OpenVDB or CGAL here.
add_library(lm_common STATIC
  errors.cpp io.cpp log.cpp memory.cpp morton.cpp numbers.cpp provenance.cpp sha256.cpp tool.cpp version.cpp)
target_link_libraries(lm_common PUBLIC nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE CLI11::CLI11)
set_source_files_properties(version.cpp PROPERTIES
  COMPILE_DEFINITIONS "LM_VERSION=\"${PROJECT_VERSION}\"")
# The MPI helpers, apart so that only the tools that run under mpirun link MPI.
add_library(lm_parallel STATIC parallel.cpp)
target_link_libraries(lm_parallel PUBLIC lm_common PRIVATE MPI::MPI_C)
