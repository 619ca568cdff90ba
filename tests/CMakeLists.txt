# Tests that cross plugins: the plugin registry with real and deliberately broken plugins, the
# search plugins on synthetic costs, the likelihood on a synthetic frame, end to end.

# mocap_add_fixture(CASE FILE_NAME SOURCE): a fixture plugin library built as
# <build>/test_fixtures/CASE/FILE_NAME.so, alone in its folder so that each test loads only it
# (most are deliberately broken, in the manner of gz-plugin's test plugins).
set(MOCAP_FIXTURES)
function(mocap_add_fixture case file_name source)
  set(target mocap_fixture_${case})
  add_library(${target} MODULE ${source})
  target_link_libraries(${target} PRIVATE mocap_core)
  set_target_properties(${target} PROPERTIES PREFIX "" OUTPUT_NAME ${file_name}
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/test_fixtures/${case})
  set(MOCAP_FIXTURES ${MOCAP_FIXTURES} ${target} PARENT_SCOPE)
endfunction()

mocap_add_fixture(broken_abi mocap_model_broken_abi fixtures/broken_abi_plugin.cc)
mocap_add_fixture(duplicate mocap_model_duplicate fixtures/duplicate_plugin.cc)
mocap_add_fixture(wrong_size mocap_model_wrong_size fixtures/wrong_size_plugin.cc)
mocap_add_fixture(no_info mocap_model_no_info fixtures/no_info_plugin.cc)
mocap_add_fixture(no_factory mocap_search_no_factory fixtures/no_factory_plugin.cc)
mocap_add_fixture(unknown_kind mocap_renderer_unknown_kind fixtures/unknown_kind_plugin.cc)
mocap_add_fixture(null_info mocap_model_null_info fixtures/null_info_plugin.cc)
mocap_add_fixture(null_name mocap_model_null_name fixtures/null_name_plugin.cc)
mocap_add_fixture(null_factory mocap_model_null_factory fixtures/null_factory_plugin.cc)

mocap_add_test(integration_tests SOURCES
  registry_test.cc
  search_test.cc
  limb_scan_test.cc
  flow_test.cc
  appearance_test.cc
  tracking_test.cc
  likelihood_test.cc
  foreground_test.cc
  silhouette_test.cc
  likelihood_conformance_test.cc
  check_test.cc
  end_to_end_test.cc
  hostile_input_test.cc
  humaneva_run_test.cc
  nothing_lost_test.cc
  report_test.cc
  motion_out_test.cc
  start_test.cc
  import_cli_test.cc
  recording_test.cc
  LIBS ${CMAKE_DL_LIBS}
  opencv_videoio)  # humaneva_run_test writes a HumanEva-I .avi
add_dependencies(integration_tests mocap_plugins ${MOCAP_FIXTURES} mocap)
