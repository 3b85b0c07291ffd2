# aro_loop: the ARO orchestrator (stages, worker pool, events and commands)
# and the worker entry points it starts as sandboxed child processes.
add_library(aro_loop STATIC
  events.cc
  progress.cc
  loop.cc
  loop_context.cc
  stages_codegen.cc
  stages_train.cc
  cut_rule.cc
  stages_judge.cc
  worker_pool.cc
  slurm.cc
  workers.cc
  worker_entry.cc
  task_table.cc
)
target_include_directories(aro_loop PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_loop PUBLIC aro_common aro_sim aro_codegen aro_rl aro_llm aro_run aro_render nlohmann_json::nlohmann_json)
target_compile_options(aro_loop PRIVATE -Wall -Wextra)

# aro_worker: the child process of training, evaluation, rendering and smoke
# tests (worker_entry.h); lands next to aro in the build folder, where
# WorkerProgram() finds it
add_executable(aro_worker worker_main.cc)
target_link_libraries(aro_worker PRIVATE aro_loop)
target_compile_options(aro_worker PRIVATE -Wall -Wextra)
