# aro_protocol: the message library. Every record that crosses a process or
# a layer boundary (worker messages, training records) is a type here with
# one ToJson/FromJson; JSON appears only at the pipe and the file. Torch-free
# and below everything that speaks it (rl, run, loop, report, ui).
add_library(aro_protocol STATIC
  code_check.cc
  physics_facts.cc
  smoke_messages.cc
  training_records.cc
  worker_messages.cc
)
target_include_directories(aro_protocol PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_protocol PUBLIC aro_common nlohmann_json::nlohmann_json)
target_compile_options(aro_protocol PRIVATE -Wall -Wextra)
