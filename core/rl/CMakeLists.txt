# aro_rl: SAC in LibTorch. LibTorch is linked PRIVATE and included only by
# sac_agent.cc; every header here is torch-free.
find_package(Torch REQUIRED)

add_library(aro_rl STATIC
  sac_config.cc
  replay_buffer.cc
  sac_agent.cc
  policy.cc
  records.cc
  trainer.cc
)
target_include_directories(aro_rl PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_rl PUBLIC aro_common aro_sim nlohmann_json::nlohmann_json
                      PRIVATE torch ${CMAKE_DL_LIBS})
target_compile_options(aro_rl PRIVATE -Wall -Wextra)
