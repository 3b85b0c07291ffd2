# aro_run: the run directory's one owner (RunStore) and its typed records.
add_library(aro_run STATIC
  event.cc
  records.cc
  run_store.cc
  run_lock.cc
)
target_include_directories(aro_run PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_run PUBLIC aro_common aro_protocol aro_codegen aro_llm nlohmann_json::nlohmann_json fmt::fmt)
target_compile_options(aro_run PRIVATE -Wall -Wextra)
