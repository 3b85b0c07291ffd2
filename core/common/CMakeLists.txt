add_library(aro_common STATIC
  log.cc
  paths.cc
  fs.cc
  mujoco_handlers.cc
)
target_include_directories(aro_common PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_definitions(aro_common PRIVATE ARO_ASSET_DIR="${ARO_ASSET_DIR}")
target_link_libraries(aro_common PUBLIC spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json mujoco::mujoco Threads::Threads)
target_compile_options(aro_common PRIVATE -Wall -Wextra)
