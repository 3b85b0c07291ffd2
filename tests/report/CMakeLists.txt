add_executable(aro_report_test
  plot_scale_test.cc
  html_report_test.cc
)
target_link_options(aro_report_test PRIVATE -Wl,--as-needed)
target_link_libraries(aro_report_test PRIVATE aro_report aro_test_fixture aro_test_support aro_test_main)
gtest_discover_tests(aro_report_test PROPERTIES LABELS unit
                     ENVIRONMENT "ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets")
