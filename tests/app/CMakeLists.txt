# the aro command line: exit codes, kill -9 / Ctrl-C then resume, bench tables
add_executable(aro_cli_test cli_test.cc)
target_link_libraries(aro_cli_test PRIVATE aro_loop aro_test_support aro_test_main Threads::Threads)
target_compile_definitions(aro_cli_test PRIVATE ARO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(aro_cli_test aro aro_worker aro_smoke_worker)
gtest_discover_tests(aro_cli_test PROPERTIES LABELS slow TIMEOUT 600
                     ENVIRONMENT "ARO_EXE=${CMAKE_BINARY_DIR}/aro;ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets"
                     DISCOVERY_TIMEOUT 60)
