file(GLOB ARO_COMMON_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
add_executable(aro_common_test ${ARO_COMMON_TEST_SOURCES})
target_link_libraries(aro_common_test PRIVATE aro_test_support aro_common GTest::gtest_main
                      Threads::Threads)
gtest_discover_tests(aro_common_test PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
