# Fuzz targets, one per reader, built with clang's libFuzzer + AddressSanitizer
# and run for a bounded time over the seed corpus (corpus/<target>/). Any crash,
# leak or sanitizer report fails the test and leaves the input in the scratch
# folder. Set LM_FUZZ_SECONDS to fuzz longer. The LMSH readers need zlib (its crc32).
find_program(LM_CLANGXX NAMES clang++ clang++-14)
if(NOT LM_CLANGXX)
  message(WARNING "clang++ not found: fuzz tests are not built (apt-get install clang libclang-rt-14-dev)")
  return()
endif()
set(LM_FUZZ_SECONDS 45 CACHE STRING "Seconds each fuzz target runs in ctest")

set(common ${PROJECT_SOURCE_DIR}/libcommon/errors.cpp)
set(surface_sources ${common} ${PROJECT_SOURCE_DIR}/formats/stl.cpp
  ${PROJECT_SOURCE_DIR}/formats/obj.cpp ${PROJECT_SOURCE_DIR}/formats/surface_io.cpp)
set(vdb_sources ${common} ${PROJECT_SOURCE_DIR}/formats/vdb_file.cpp
  ${PROJECT_SOURCE_DIR}/formats/vdb_validate.cpp
  ${PROJECT_SOURCE_DIR}/formats/zones.cpp ${PROJECT_SOURCE_DIR}/libcommon/provenance.cpp
  ${PROJECT_SOURCE_DIR}/libcommon/sha256.cpp ${PROJECT_SOURCE_DIR}/libcommon/io.cpp
  ${PROJECT_SOURCE_DIR}/libcommon/memory.cpp ${PROJECT_SOURCE_DIR}/libcommon/numbers.cpp)

function(lm_fuzz_test name libs)
  set(sources ${ARGN})
  add_test(NAME fuzz.${name}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzz.sh "${LM_CLANGXX}" "${PROJECT_SOURCE_DIR}"
            ${CMAKE_CURRENT_BINARY_DIR}/${name} ${LM_FUZZ_SECONDS}
            ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} "${libs}"
            ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp ${sources})
  set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT 900)
endfunction()

set(edit_text_sources ${common} ${PROJECT_SOURCE_DIR}/libcommon/numbers.cpp
  ${PROJECT_SOURCE_DIR}/formats/zones.cpp ${PROJECT_SOURCE_DIR}/tools/sdfedit/operations.cpp
  ${PROJECT_SOURCE_DIR}/tools/sdfedit/shapes.cpp ${PROJECT_SOURCE_DIR}/tools/sdfedit/pattern.cpp
  ${PROJECT_SOURCE_DIR}/tools/ffd/lattice.cpp ${PROJECT_SOURCE_DIR}/formats/cell_values.cpp)

set(lmsh_sources ${common} ${PROJECT_SOURCE_DIR}/formats/lmsh.cpp ${PROJECT_SOURCE_DIR}/formats/crc32.cpp ${PROJECT_SOURCE_DIR}/formats/zones.cpp
  ${PROJECT_SOURCE_DIR}/libcommon/io.cpp ${PROJECT_SOURCE_DIR}/libcommon/memory.cpp
  ${PROJECT_SOURCE_DIR}/libcommon/provenance.cpp ${PROJECT_SOURCE_DIR}/libcommon/sha256.cpp)

set(fluent_msh_sources ${PROJECT_SOURCE_DIR}/formats/fluent_msh_read.cpp ${PROJECT_SOURCE_DIR}/formats/fluent_msh.cpp
  ${lmsh_sources})

lm_fuzz_test(surface "-lz" ${surface_sources})
lm_fuzz_test(fluent_msh "-lz" ${fluent_msh_sources})
lm_fuzz_test(lmsh "-lz" ${lmsh_sources})
lm_fuzz_test(edit_text "-I/usr/include/eigen3" ${edit_text_sources})
lm_fuzz_test(vdb "-lopenvdb -ltbb -lblosc -lz -lImath-3_1" ${vdb_sources})
