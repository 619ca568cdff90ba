# The framework library: interfaces (the plugin ABI) and the shared machinery.
# The commit recorded in every result's provenance, read at build time (not at configure time,
# which would go stale with every commit after it).
set(MOCAP_GIT_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/mocap_git_commit.h)
add_custom_target(mocap_git_commit
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DOUTPUT=${MOCAP_GIT_HEADER}
          -P ${CMAKE_SOURCE_DIR}/cmake/GitCommit.cmake
  BYPRODUCTS ${MOCAP_GIT_HEADER}
  COMMENT "Reading the git commit")

add_library(mocap_framework SHARED
  src/body_model.cc
  src/bvh.cc
  src/camera.cc
  src/config.cc
  src/decomposition.cc
  src/edge_prior.cc
  src/experiment.cc
  src/ik.cc
  src/interfaces.cc
  src/io.cc
  src/mesh.cc
  src/metric.cc
  src/observation.cc
  src/particles.cc
  src/registry.cc
  src/render.cc
  src/sequence.cc
  src/skeleton.cc
  src/skinned_mesh.cc
  src/synth.cc
  src/synth_body.cc
  src/synth_mocap.cc
  src/synth_motion.cc
  src/synth_options.cc
  src/synth_room.cc
  src/synth_sensor.cc)
target_include_directories(mocap_framework PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mocap_framework
  PUBLIC Eigen3::Eigen ${OpenCV_LIBS} nlohmann_json::nlohmann_json TBB::tbb
  PRIVATE mocap_flags Boost::filesystem Ceres::ceres assimp::assimp ${CMAKE_DL_LIBS} Threads::Threads)
target_include_directories(mocap_framework PUBLIC ${OpenCV_INCLUDE_DIRS})
add_dependencies(mocap_framework mocap_git_commit)
target_include_directories(mocap_framework PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
# The framework's symbols are the plugins' API: default visibility here only.
set_target_properties(mocap_framework PROPERTIES CXX_VISIBILITY_PRESET default VISIBILITY_INLINES_HIDDEN OFF)

add_executable(mocap cli/main.cc cli/commands.cc cli/report.cc cli/bench.cc)
target_link_libraries(mocap PRIVATE mocap_framework mocap_flags Boost::program_options)
set_target_properties(mocap PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

if(MOCAP_BUILD_TESTS)
  mocap_add_test(framework_tests SOURCES
    src/bvh_test.cc
    src/camera_test.cc
    src/config_test.cc
    src/edge_prior_test.cc
    src/experiment_test.cc
    src/ik_test.cc
    src/metric_test.cc
    src/observation_test.cc
    src/particles_test.cc
    src/render_test.cc
    src/sequence_test.cc
    src/skeleton_test.cc
    src/skinned_mesh_test.cc
    src/synth_test.cc
    ${CMAKE_SOURCE_DIR}/plugins/models/cone_body/cone_body.cc  # a concrete body for synth_test
    LIBS Ceres::ceres)
endif()
