add_executable(aro_protocol_test protocol_test.cc)
target_link_libraries(aro_protocol_test PRIVATE aro_protocol aro_test_support aro_test_main)
# a loaded machine (a build beside it) can take over the default 5 s to list the tests
gtest_discover_tests(aro_protocol_test PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
