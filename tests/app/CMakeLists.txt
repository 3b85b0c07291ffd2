# the aro command line: exit codes, kill -9 / Ctrl-C then resume, bench tables
add_executable(aro_cli_test cli_test.cc)
target_link_libraries(aro_cli_test PRIVATE aro_loop aro_test_support aro_test_main Threads::Threads)
target_compile_definitions(aro_cli_test PRIVATE ARO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(aro_cli_test aro aro_worker aro_smoke_worker)
gtest_discover_tests(aro_cli_test PROPERTIES LABELS slow TIMEOUT 600
                     ENVIRONMENT "ARO_EXE=${CMAKE_BINARY_DIR}/aro;ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets"
                     DISCOVERY_TIMEOUT 60)

# `aro export` run in Debian's python3-torch against our C++ policy
add_executable(aro_export_test export_test.cc)
target_link_libraries(aro_export_test PRIVATE aro_rl aro_test_support aro_test_main)
target_compile_definitions(aro_export_test PRIVATE ARO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(aro_export_test aro)
gtest_discover_tests(aro_export_test PROPERTIES LABELS slow TIMEOUT 300
                     ENVIRONMENT "ARO_EXE=${CMAKE_BINARY_DIR}/aro;ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets"
                     DISCOVERY_TIMEOUT 60)
