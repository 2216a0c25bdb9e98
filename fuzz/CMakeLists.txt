# libFuzzer targets for the text parsers (PAIRDEPTH_FUZZ=ON; scripts/fuzz runs them).
#
# Configure a separate build folder with clang, e.g.
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DPAIRDEPTH_FUZZ=ON \
#     -DPAIRDEPTH_BUILD_TESTS=OFF -DPAIRDEPTH_BUILD_BENCH=OFF -DPAIRDEPTH_BUILD_EXE=OFF
#
# Every fuzz target catches pairdepth::InputError only (expected rejection of bad input);
# any other exception, a sanitizer report or a failed round-trip check aborts = a finding.

if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "PAIRDEPTH_FUZZ needs clang (libFuzzer); configure with CXX=clang++ "
                      "(got ${CMAKE_CXX_COMPILER_ID})")
endif()
foreach(option PAIRDEPTH_BUILD_TESTS PAIRDEPTH_BUILD_BENCH PAIRDEPTH_BUILD_EXE)
  if(${option})
    message(WARNING "PAIRDEPTH_FUZZ: ${option} is ON; fuzz builds normally turn it OFF "
                    "(scripts/fuzz does)")
  endif()
endforeach()

# Sanitizer flags for everything the parsers run: UB must abort (not just print) so that
# libFuzzer sees it; coverage instrumentation without libFuzzer's main for the libraries.
set(PAIRDEPTH_FUZZ_SANITIZERS address,undefined)
set(PAIRDEPTH_FUZZ_COMPILE_FLAGS
    -fsanitize=${PAIRDEPTH_FUZZ_SANITIZERS} -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer -g)

# The libraries are created in src/pairdepth before this folder is read, so directory-wide
# add_compile_options() would not reach them; add the flags to the targets themselves.
foreach(lib pairdepth_util pairdepth_geometry pairdepth_io)
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link ${PAIRDEPTH_FUZZ_COMPILE_FLAGS})
endforeach()

function(pairdepth_add_fuzzer name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE pairdepth_io pairdepth_warnings)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${PAIRDEPTH_FUZZ_COMPILE_FLAGS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,${PAIRDEPTH_FUZZ_SANITIZERS})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()

pairdepth_add_fuzzer(fuzz_frames_csv)
pairdepth_add_fuzzer(fuzz_recording_json)
pairdepth_add_fuzzer(fuzz_tum_list)
pairdepth_add_fuzzer(fuzz_intrinsics_json)
pairdepth_add_fuzzer(fuzz_k4a_calibration)
pairdepth_add_fuzzer(fuzz_topic_selection)

add_custom_target(pairdepth_fuzzers
  DEPENDS fuzz_frames_csv fuzz_recording_json fuzz_tum_list fuzz_intrinsics_json
          fuzz_k4a_calibration
          fuzz_topic_selection)
