# mocap_add_plugin(KIND NAME SOURCES... [LIBS ...]): see MocapPlugin.cmake (installed with the SDK).
include(MocapPlugin)

# mocap_add_test(NAME SOURCES ... [LIBS ...]): a GoogleTest executable registered with ctest.
function(mocap_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE mocap_framework mocap_flags GTest::gtest_main ${ARG_LIBS})
  # The test helpers every suite may use (test_data.h: the shared-data lookup).
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/framework/src)
  target_compile_definitions(${name} PRIVATE
    MOCAP_PLUGIN_DIR="${CMAKE_BINARY_DIR}/plugins"
    MOCAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    MOCAP_BINARY_DIR="${CMAKE_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "MOCAP_PLUGIN_PATH=")
endfunction()
