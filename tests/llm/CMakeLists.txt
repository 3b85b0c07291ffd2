find_package(PkgConfig REQUIRED)
# Debian's cpp-httplib is a compiled library; its .pc carries the defines the
# library was built with (OpenSSL, zlib, brotli), which the header must see
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

add_executable(aro_llm_test
  openai_provider_test.cc
  reply_parser_test.cc
  prompts_test.cc
  transcript_test.cc
  rules_provider_test.cc
  rules_registry_test.cc
  settings_test.cc
)
target_link_libraries(aro_llm_test PRIVATE aro_llm aro_test_support aro_test_main
                      PkgConfig::HTTPLIB Threads::Threads)
target_compile_definitions(aro_llm_test PRIVATE ARO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(aro_llm_test PROPERTIES LABELS unit
                     ENVIRONMENT "ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets")
