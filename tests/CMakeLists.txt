# Four tiers (STYLE.md, habit 11): unit tests (GoogleTest, mirroring the source
# tree), one shell test per tool in its own scratch folder, pipeline tests, and
# fuzz targets for every reader.
include(GoogleTest)

set(LM_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)
file(GLOB_RECURSE LM_UNIT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(lm_unit_tests ${LM_UNIT_SOURCES})
target_compile_definitions(lm_unit_tests PRIVATE
  LM_GEOMETRY_DIR="${LM_TEST_DATA}/geometry" LM_TEST_DATA_DIR="${LM_TEST_DATA}")
target_link_libraries(lm_unit_tests PRIVATE lm_rsfit lm_meshslice lm_layermesh lm_octmesh lm_meshcheck lm_formats_vtk lm_stl2sdf lm_sdf2stl lm_sdfslice lm_ffd lm_sdfedit lm_formats_vdb
  lm_formats lm_common GTest::gtest GTest::gtest_main VTK::CommonCore VTK::CommonDataModel VTK::IOXML)
gtest_discover_tests(lm_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# Tool tests: tests/tools/<tool>.test (bash), each run in its own scratch folder with the
# built tools on PATH. contract.test is the meta-test over every tool.
get_property(LM_TOOLS GLOBAL PROPERTY LM_TOOLS)
string(REPLACE ";" " " LM_TOOLS "${LM_TOOLS}")  # one ENVIRONMENT entry, space-separated
file(GLOB LM_TOOL_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*.test)
foreach(script ${LM_TOOL_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME tool.${name}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/run_tool_test.sh ${script}
            ${CMAKE_CURRENT_BINARY_DIR}/scratch/${name})
  set_tests_properties(tool.${name} PROPERTIES LABELS tool
    ENVIRONMENT "LM_BIN=${PROJECT_BINARY_DIR}/bin;LM_TOOLS=${LM_TOOLS};LM_DATA=${LM_TEST_DATA};LM_SOURCE=${PROJECT_SOURCE_DIR}")
endforeach()

if(LM_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
