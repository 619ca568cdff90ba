# mocap_add_plugin(KIND NAME SOURCES... [LIBS libs...]): a plugin library mocap_<kind>_<name>.so,
# loaded by `mocap` at run time. It links mocap::core (the interfaces, config, registry) and
# mocap::flags, plus LIBS: the other layers it uses (mocap::vision for observations, rendering
# and the edge prior; mocap::body for skinned meshes; mocap::tools) and anything else (Ceres::ceres).
# The same function serves the project's own plugins and, installed beside mocapConfig.cmake,
# plugins built out of tree against find_package(mocap).
#
#   MOCAP_PLUGIN_OUTPUT_DIRECTORY  where the library is built (default: <build>/plugins)
#   MOCAP_PLUGIN_INSTALL_DIR       where `cmake --install` puts it (default: lib/mocap/plugins,
#                                  the folder the installed `mocap` loads its built-in plugins from)
include_guard(GLOBAL)
include(GNUInstallDirs)

if(NOT DEFINED MOCAP_PLUGIN_OUTPUT_DIRECTORY)
  set(MOCAP_PLUGIN_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/plugins)
endif()
if(NOT DEFINED MOCAP_PLUGIN_INSTALL_DIR)
  set(MOCAP_PLUGIN_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/mocap/plugins)
endif()

function(mocap_add_plugin kind name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  if(NOT ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "mocap_add_plugin(${kind} ${name}): no source files")
  endif()
  set(target mocap_${kind}_${name})
  add_library(${target} MODULE ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${target} PRIVATE mocap::core mocap::flags ${ARG_LIBS})
  # Installed, a plugin finds the framework's libraries relative to itself ($ORIGIN), never
  # through the absolute paths of the tree it was built in.
  file(RELATIVE_PATH lib_from_plugin /${MOCAP_PLUGIN_INSTALL_DIR} /${CMAKE_INSTALL_LIBDIR})
  # Hidden visibility: a plugin exports only its two names (plugin.h).
  set_target_properties(${target} PROPERTIES
    PREFIX ""
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${MOCAP_PLUGIN_OUTPUT_DIRECTORY}
    INSTALL_RPATH "$ORIGIN/${lib_from_plugin}")
  if(TARGET mocap_plugins)  # the project's own build: `make mocap_plugins` builds them all
    add_dependencies(mocap_plugins ${target})
  endif()
  install(TARGETS ${target} LIBRARY DESTINATION ${MOCAP_PLUGIN_INSTALL_DIR})
endfunction()
