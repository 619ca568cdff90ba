mocap_add_plugin(model skinned_mesh skinned_mesh.cc LIBS mocap::body)
if(MOCAP_BUILD_TESTS)
  # Its own test binary: the plugin's exported factory would clash with cone_body's in framework_tests.
  mocap_add_test(skinned_mesh_plugin_tests SOURCES skinned_mesh.cc skinned_mesh_test.cc skinned_mesh_retarget_test.cc)
  # The synthesizer's private header: a test checks that it labels meshes as the plugin does.
  target_include_directories(skinned_mesh_plugin_tests PRIVATE ${CMAKE_SOURCE_DIR}/framework/src)
endif()
