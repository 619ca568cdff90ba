# The fuzz targets, one per reader of user files; tests/fuzz/run.sh runs them on their corpora in
# corpus/<target>/.
#   MOCAP_FUZZ (clang): libFuzzer executables <build>/fuzz/<target>; the libraries are compiled
#     with -fsanitize=fuzzer-no-link (top-level CMakeLists.txt), so the coverage that guides the
#     fuzzer reaches into the parsers.
#   otherwise: the same targets linked with replay_main.cc (<build>/fuzz/<target>_replay), which
#     feeds each file once, so that the ordinary test suite replays every committed seed too.
# Either way ctest replays the committed corpus (fuzz_corpus_<target>): the seeds, including the
# inputs that once crashed a reader, stay regression tests.
set(MOCAP_FUZZ_TARGETS fuzz_manifest fuzz_set fuzz_cal fuzz_sequence_csv fuzz_bvh
  fuzz_c3d fuzz_calibration_yaml)
foreach(target ${MOCAP_FUZZ_TARGETS})
  if(MOCAP_FUZZ)
    set(exe ${target})
    add_executable(${exe} ${target}.cc)
    target_compile_options(${exe} PRIVATE -fsanitize=fuzzer)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
  else()
    set(exe ${target}_replay)
    add_executable(${exe} ${target}.cc replay_main.cc)
  endif()
  target_link_libraries(${exe} PRIVATE mocap_framework mocap_flags)
  set_target_properties(${exe} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  # Files, not the folder, so that libFuzzer never writes into it.
  file(GLOB seeds CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target}/*)
  add_test(NAME fuzz_corpus_${target} COMMAND ${exe} ${seeds})
endforeach()
if(MOCAP_FUZZ)
  add_custom_target(mocap_fuzzers DEPENDS ${MOCAP_FUZZ_TARGETS})
endif()
