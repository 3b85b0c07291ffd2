# the LLM layer: providers (rules, openai over libcurl, replay), prompts,
# reply parsing, transcripts. The rules provider reads robot defaults from
# the robot registry (aro_sim). libcurl is PRIVATE: no header here includes it.
find_package(CURL REQUIRED)
add_library(aro_llm STATIC
  usage_meter.cc
  openai_provider.cc
  reply_parser.cc
  prompts.cc
  transcript.cc
  rules_provider.cc
  settings.cc
  modules.cc
  provider.cc
)
target_include_directories(aro_llm PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_llm PUBLIC aro_common aro_protocol nlohmann_json::nlohmann_json PRIVATE aro_sim CURL::libcurl fmt::fmt)
target_compile_options(aro_llm PRIVATE -Wall -Wextra)
