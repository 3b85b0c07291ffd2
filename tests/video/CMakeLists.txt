add_executable(aro_video_test
  image_test.cc
  video_writer_test.cc
)
# the support library pulls in every module; drop the shared libraries these
# tests never call (libtorch alone costs a second of start-up per test)
target_link_options(aro_video_test PRIVATE -Wl,--as-needed)
target_link_libraries(aro_video_test PRIVATE aro_video aro_test_support aro_test_main)
# a loaded machine (a build beside it) can take over the default 5 s to list the tests
gtest_discover_tests(aro_video_test PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
