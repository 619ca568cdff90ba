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

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options filesystem)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(Ceres REQUIRED)
find_package(TBB REQUIRED)
find_package(assimp REQUIRED)
find_package(Threads REQUIRED)

# Flags that every target of the project shares (warnings, ABI-relevant definitions).
add_library(mocap_flags INTERFACE)
target_compile_options(mocap_flags INTERFACE -Wall -Wextra -Wno-unused-parameter)
target_compile_definitions(mocap_flags INTERFACE MOCAP_VERSION="${PROJECT_VERSION}")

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
endif()
