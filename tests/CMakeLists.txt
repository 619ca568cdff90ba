# Tests that cross plugins: the plugin registry with real and deliberately broken plugins, the
# search plugins on synthetic costs, the likelihood on a synthetic frame, end-to-end runs.
add_library(mocap_broken_abi MODULE fixtures/broken_abi_plugin.cc)
target_link_libraries(mocap_broken_abi PRIVATE mocap_core)
set_target_properties(mocap_broken_abi PROPERTIES PREFIX "" OUTPUT_NAME mocap_model_broken_abi
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/test_fixtures/broken_abi)
add_library(mocap_duplicate MODULE fixtures/duplicate_plugin.cc)
target_link_libraries(mocap_duplicate PRIVATE mocap_core)
set_target_properties(mocap_duplicate PROPERTIES PREFIX "" OUTPUT_NAME mocap_model_duplicate
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/test_fixtures/duplicate)

mocap_add_test(integration_tests SOURCES
  registry_test.cc
  search_test.cc
  likelihood_test.cc
  silhouette_test.cc
  check_test.cc
  end_to_end_test.cc)
add_dependencies(integration_tests mocap_plugins mocap_broken_abi mocap_duplicate mocap)
