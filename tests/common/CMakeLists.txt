file(GLOB ARO_COMMON_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
add_executable(aro_common_test ${ARO_COMMON_TEST_SOURCES})
target_link_libraries(aro_common_test PRIVATE aro_test_support aro_common aro_test_main
                      Threads::Threads)
# the guard's DISABLED_ tests fail on purpose; mujoco_guard_test.cc runs them in a child
gtest_discover_tests(aro_common_test TEST_FILTER "-*.DISABLED_*"
                     PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
