cmake_minimum_required(VERSION 3.25)
project(aro_workbench VERSION 0.1.0 LANGUAGES C CXX)

option(ARO_BUILD_GUI "Build the ImGui workbench (needs GLFW and Dear ImGui)" ON)
option(ARO_BUILD_TESTS "Build the GoogleTest suite" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()
# the executable lands at build/aro, as the README promises
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# MuJoCo 2.2.2's version file accepts any newer version; aro checks
# mj_version() at start-up as well.
find_package(mujoco 2.2.2 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

# where the running program finds assets/ unless ARO_ASSETS overrides it
set(ARO_ASSET_DIR "${CMAKE_SOURCE_DIR}/assets")

add_subdirectory(core)
if(ARO_BUILD_GUI AND EXISTS ${CMAKE_SOURCE_DIR}/ui/CMakeLists.txt)
  add_subdirectory(ui)
endif()
add_subdirectory(app)

if(ARO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
