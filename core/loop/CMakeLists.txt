# aro_loop: the ARO orchestrator, its run directory, events and commands,
# and the worker entry points it starts as sandboxed child processes.
add_library(aro_loop STATIC
  events.cc
  progress.cc
  loop.cc
  backend.cc
  workers.cc
)
target_include_directories(aro_loop PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_loop PUBLIC aro_common aro_sim aro_codegen aro_rl aro_llm nlohmann_json::nlohmann_json)
target_compile_options(aro_loop PRIVATE -Wall -Wextra)
