cmake_minimum_required(VERSION 3.18)
project(mocap VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Hidden visibility everywhere: a plugin exports only its two names (plugin.h), the framework
# only what its headers mark.
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(MOCAP_BUILD_TESTS "Build the GoogleTest suites" ON)
option(MOCAP_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MOCAP_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; implies MOCAP_SANITIZE)" OFF)

# Sanitizers on every target of the tree (framework libraries, plugins, tests, fuzzers), compiled
# and linked alike: the plugins are shared libraries dlopen()ed by Boost.DLL, and their
# instrumentation resolves against the runtime linked statically into the executable.
# float-cast-overflow is in clang's "undefined" group already (not in older GCC's); named
# anyway so that the check is there whichever compiler builds.
if(MOCAP_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MOCAP_FUZZ needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  set(MOCAP_SANITIZE ON CACHE BOOL "" FORCE)
endif()
if(MOCAP_SANITIZE)
  set(mocap_sanitizer_flags -fsanitize=address,undefined -fsanitize=float-cast-overflow
      -fno-sanitize-recover=all -fno-omit-frame-pointer)
  if(MOCAP_FUZZ)
    # Coverage for the fuzzers in every library they reach; libFuzzer itself is linked only
    # into the fuzz targets (tests/fuzz).
    list(APPEND mocap_sanitizer_flags -fsanitize=fuzzer-no-link)
  endif()
  add_compile_options(${mocap_sanitizer_flags})
  add_link_options(${mocap_sanitizer_flags})
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d videoio video)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options filesystem)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(Ceres REQUIRED)
find_package(TBB REQUIRED)
find_package(assimp REQUIRED)
find_package(Threads REQUIRED)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Flags that every target of the project shares (warnings, ABI-relevant definitions); exported
# as mocap::flags for plugins built out of tree.
add_library(mocap_flags INTERFACE)
add_library(mocap::flags ALIAS mocap_flags)
target_compile_options(mocap_flags INTERFACE -Wall -Wextra -Wno-unused-parameter)
target_compile_definitions(mocap_flags INTERFACE MOCAP_VERSION="${PROJECT_VERSION}")
set_target_properties(mocap_flags PROPERTIES EXPORT_NAME flags)
install(TARGETS mocap_flags EXPORT mocapTargets)

# Installed: bin/mocap, lib/libmocap_<layer>.so, lib/mocap/plugins/mocap_<kind>_<name>.so,
# include/mocap/*.h and lib/cmake/mocap/ (find_package(mocap)). Everything finds everything else
# through $ORIGIN-relative RPATHs, so the prefix can be moved.
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(MocapHelpers)

if(MOCAP_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
endif()

add_subdirectory(framework)
add_subdirectory(plugins)
if(MOCAP_BUILD_TESTS)
  add_subdirectory(tests)
  add_subdirectory(tests/fuzz)  # libFuzzer targets with MOCAP_FUZZ, corpus replays always
endif()

# The SDK's CMake package: mocapConfig.cmake, its version file, the exported targets and
# mocap_add_plugin().
file(STRINGS framework/include/mocap/plugin.h abi_line REGEX "^#define MOCAP_PLUGIN_ABI_VERSION ")
string(REGEX REPLACE ".* ([0-9]+)$" "\\1" MOCAP_PLUGIN_ABI_VERSION "${abi_line}")
set(MOCAP_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/mocap)
configure_package_config_file(cmake/mocapConfig.cmake.in ${CMAKE_BINARY_DIR}/mocapConfig.cmake
  INSTALL_DESTINATION ${MOCAP_CMAKE_DIR} PATH_VARS MOCAP_PLUGIN_INSTALL_DIR)
# 0.x: a minor version may change the libraries' API, so only the same minor version matches.
write_basic_package_version_file(${CMAKE_BINARY_DIR}/mocapConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(EXPORT mocapTargets NAMESPACE mocap:: DESTINATION ${MOCAP_CMAKE_DIR})
install(FILES ${CMAKE_BINARY_DIR}/mocapConfig.cmake ${CMAKE_BINARY_DIR}/mocapConfigVersion.cmake
              cmake/MocapPlugin.cmake
        DESTINATION ${MOCAP_CMAKE_DIR})
