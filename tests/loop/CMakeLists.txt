find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

add_executable(aro_loop_test loop_test.cc)
target_link_libraries(aro_loop_test PRIVATE aro_loop aro_test_support aro_test_main
                      PkgConfig::HTTPLIB Threads::Threads)
# the loop's workers run aro_worker and aro_smoke_worker, which land next to
# this test in the build folder; the loop needs no aro executable
add_dependencies(aro_loop_test aro_worker aro_smoke_worker)
gtest_discover_tests(aro_loop_test PROPERTIES LABELS slow TIMEOUT 600
                     ENVIRONMENT "ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets"
                     DISCOVERY_TIMEOUT 60)

# the benchmark-table logic with a stand-in for the loop (no training), and
# the cut rule on synthetic curves
add_executable(aro_task_table_test task_table_test.cc cut_rule_test.cc)
target_link_libraries(aro_task_table_test PRIVATE aro_loop aro_test_support aro_test_main)
gtest_discover_tests(aro_task_table_test PROPERTIES LABELS unit
                     ENVIRONMENT "ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets")
