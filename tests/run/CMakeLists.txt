add_executable(aro_run_test run_store_test.cc)
target_link_libraries(aro_run_test PRIVATE aro_run aro_test_support aro_test_main)
target_compile_definitions(aro_run_test PRIVATE ARO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# a loaded machine (a build beside it) can take over the default 5 s to list the tests
gtest_discover_tests(aro_run_test PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
