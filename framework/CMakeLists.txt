# The framework, as four shared libraries by layer, so that a plugin links what it uses:
#
#   mocap_core    interfaces (the plugin ABI), config, registry, body model, skeleton, camera, ...
#     |     \
#   mocap_vision  mocap_body     images and rendering (OpenCV imgproc) | skinned meshes (assimp)
#          \      /
#         mocap_tools            sequences, synthesizer, BVH, inverse kinematics (Ceres),
#                                experiments: what the `mocap` command and the tests use
#
# A layer uses only the layers above it (no cycles). Exported as mocap::core, mocap::vision,
# mocap::body, mocap::tools (find_package(mocap), see cmake/mocapConfig.cmake.in).

# ---- Sources, one list per layer: adding a source file to a layer is one line here. ----------
set(MOCAP_CORE_SOURCES
  src/body_model.cc
  src/camera.cc
  src/config.cc
  src/decomposition.cc
  src/interfaces.cc
  src/io.cc
  src/likelihood_sum.cc
  src/mesh.cc
  src/metric.cc
  src/particles.cc
  src/profile.cc
  src/registry.cc
  src/skeleton.cc
)
set(MOCAP_VISION_SOURCES
  src/chamfer.cc
  src/decomposed_likelihood.cc
  src/edge_prior.cc
  src/observation.cc
  src/render.cc
)
set(MOCAP_BODY_SOURCES
  src/skinned_mesh.cc
  src/skinned_mesh_load.cc
)
set(MOCAP_TOOLS_SOURCES
  src/bvh.cc
  src/c3d.cc
  src/calibration_import.cc
  src/dataset.cc
  src/humaneva.cc
  src/experiment.cc
  src/image_fit.cc
  src/initialization.cc
  src/ik.cc
  src/import.cc
  src/manifest.cc
  src/motion_export.cc
  src/overlay.cc
  src/plot.cc
  src/prediction.cc
  src/smoothing.cc
  src/provenance.cc
  src/results_folder.cc
  src/sequence.cc
  src/synth.cc
  src/synth_body.cc
  src/synth_mocap.cc
  src/synth_motion.cc
  src/synth_options.cc
  src/synth_room.cc
  src/synth_sensor.cc
  src/tracker.cc
)

# ---- The libraries: PUBLIC = what the layer's headers (or the plugins built on it) need. -------
# mocap_add_layer(NAME SOURCES ... [PUBLIC libs...] [PRIVATE libs...])
function(mocap_add_layer layer)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  set(target mocap_${layer})
  add_library(${target} SHARED ${ARG_SOURCES})
  add_library(mocap::${layer} ALIAS ${target})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(${target} PUBLIC cxx_std_17)
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC} PRIVATE mocap_flags ${ARG_PRIVATE})
  # The framework's symbols are the plugins' API: default visibility here only. Installed
  # libraries find each other in their own folder.
  set_target_properties(${target} PROPERTIES
    EXPORT_NAME ${layer}
    CXX_VISIBILITY_PRESET default VISIBILITY_INLINES_HIDDEN OFF
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib
    INSTALL_RPATH "$ORIGIN")
  install(TARGETS ${target} EXPORT mocapTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endfunction()

mocap_add_layer(core SOURCES ${MOCAP_CORE_SOURCES}
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json opencv_core
  PRIVATE Boost::filesystem ${CMAKE_DL_LIBS})
# The installed `mocap` finds its built-in plugins at this path relative to its bin/ folder.
file(RELATIVE_PATH MOCAP_PLUGIN_DIR_FROM_BIN ${CMAKE_INSTALL_FULL_BINDIR}
     ${CMAKE_INSTALL_PREFIX}/${MOCAP_PLUGIN_INSTALL_DIR})
set_source_files_properties(src/registry.cc PROPERTIES
  COMPILE_DEFINITIONS MOCAP_PLUGIN_DIR_FROM_BIN="${MOCAP_PLUGIN_DIR_FROM_BIN}")

# TBB is public: the likelihoods built on this layer evaluate poses in parallel with it.
mocap_add_layer(vision SOURCES ${MOCAP_VISION_SOURCES}
  PUBLIC mocap_core opencv_imgproc TBB::tbb)

mocap_add_layer(body SOURCES ${MOCAP_BODY_SOURCES}
  PUBLIC mocap_core
  PRIVATE assimp::assimp)

# imgcodecs is public: sequences are images on disk, and their users read and write them too.
mocap_add_layer(tools SOURCES ${MOCAP_TOOLS_SOURCES}
  PUBLIC mocap_core mocap_vision mocap_body opencv_imgcodecs
  PRIVATE Ceres::ceres TBB::tbb Threads::Threads
  opencv_videoio  # HumanEva-I's .avi videos (humaneva.cc), imported recordings (import.cc)
  opencv_calib3d)  # cv::Rodrigues of imported calibrations (calibration_import.cc)
# The commit recorded in every result's provenance, read at build time (not at configure time,
# which would go stale with every commit after it).
set(MOCAP_GIT_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/mocap_git_commit.h)
add_custom_target(mocap_git_commit
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DOUTPUT=${MOCAP_GIT_HEADER}
          -P ${CMAKE_SOURCE_DIR}/cmake/GitCommit.cmake
  BYPRODUCTS ${MOCAP_GIT_HEADER}
  COMMENT "Reading the git commit")
add_dependencies(mocap_tools mocap_git_commit)
target_include_directories(mocap_tools PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

# Everything at once, for the tests (and users of the single library of old).
add_library(mocap_framework INTERFACE)
add_library(mocap::framework ALIAS mocap_framework)
target_link_libraries(mocap_framework INTERFACE mocap_core mocap_vision mocap_body mocap_tools)
set_target_properties(mocap_framework PROPERTIES EXPORT_NAME framework)
install(TARGETS mocap_framework EXPORT mocapTargets)

install(DIRECTORY include/mocap DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

add_executable(mocap cli/main.cc cli/commands.cc cli/report.cc cli/bench.cc cli/bench_measure.cc
  cli/bench_scaling.cc
  cli/motion_out.cc
  cli/import.cc)
target_link_libraries(mocap PRIVATE mocap_tools mocap_flags Boost::program_options TBB::tbb)
file(RELATIVE_PATH MOCAP_LIB_FROM_BIN ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_LIBDIR})
set_target_properties(mocap PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  INSTALL_RPATH "$ORIGIN/${MOCAP_LIB_FROM_BIN}")
install(TARGETS mocap RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(MOCAP_BUILD_TESTS)
  mocap_add_test(framework_tests SOURCES
    src/bvh_test.cc
    src/c3d_test.cc
    src/camera_test.cc
    src/chamfer_test.cc
    src/config_test.cc
    src/edge_prior_test.cc
    src/experiment_test.cc
    src/humaneva_test.cc
    src/initialization_test.cc
    src/ik_test.cc
    src/import_test.cc
    src/metric_test.cc
    src/motion_export_test.cc
    src/observation_test.cc
    src/particles_test.cc
    src/plot_test.cc
    src/prediction_test.cc
    src/smoothing_test.cc
    src/profile_test.cc
    src/render_test.cc
    src/sequence_test.cc
    src/skeleton_test.cc
    src/skinned_mesh_test.cc
    src/synth_test.cc
    ${CMAKE_SOURCE_DIR}/plugins/models/cone_body/cone_body.cc  # a concrete body for synth_test
    LIBS Ceres::ceres opencv_calib3d  # calib3d: the reference projections of camera_test, import_test
    opencv_videoio)  # import_test writes videos
endif()
