file(GLOB ARO_SIM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
add_executable(aro_sim_test ${ARO_SIM_TEST_SOURCES})
target_link_libraries(aro_sim_test PRIVATE aro_test_support aro_sim aro_test_main)
gtest_discover_tests(aro_sim_test PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
