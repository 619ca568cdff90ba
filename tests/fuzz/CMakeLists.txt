# libFuzzer targets (MOCAP_FUZZ, clang): one executable per reader, built as
# <build>/fuzz/<target>; tests/fuzz/run.sh runs them on their corpora in corpus/<target>/.
# The libraries are compiled with -fsanitize=fuzzer-no-link (top-level CMakeLists.txt), so the
# coverage that guides the fuzzer reaches into the parsers.
foreach(target fuzz_manifest fuzz_set fuzz_cal fuzz_sequence_csv fuzz_bvh)
  add_executable(${target} ${target}.cc)
  target_link_libraries(${target} PRIVATE mocap_framework mocap_flags)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  # ctest replays the committed corpus (each file once, no fuzzing): the seeds stay valid
  # regression inputs. Files, not the folder, so that libFuzzer never writes into it.
  file(GLOB seeds CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target}/*)
  add_test(NAME fuzz_corpus_${target} COMMAND ${target} ${seeds})
endforeach()
add_custom_target(mocap_fuzzers DEPENDS fuzz_manifest fuzz_set fuzz_cal fuzz_sequence_csv fuzz_bvh)
