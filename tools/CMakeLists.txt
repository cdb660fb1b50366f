# One folder per tool: main.cpp (thin) + the tool's library (the logic the tests call).
set(LM_TOOL_DIR ${PROJECT_BINARY_DIR}/bin)

# lm_add_tool(NAME LIBRARY): the executable NAME from NAME/main.cpp, recorded for the
# contract meta-test (tests/tools/contract.sh runs --help and --version on each).
function(lm_add_tool name library)
  add_executable(${name} main.cpp)
  target_link_libraries(${name} PRIVATE ${library})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${LM_TOOL_DIR})
  set_property(GLOBAL APPEND PROPERTY LM_TOOLS ${name})
endfunction()

add_subdirectory(stl2sdf)
add_subdirectory(sdf2stl)
add_subdirectory(sdfslice)
add_subdirectory(sdfedit)
add_subdirectory(ffd)
add_subdirectory(octmesh)
add_subdirectory(meshslice)
add_subdirectory(mesh2fluent)
add_subdirectory(meshcheck)
add_subdirectory(layermesh)
add_subdirectory(rsfit)
