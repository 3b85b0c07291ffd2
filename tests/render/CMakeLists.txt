add_executable(aro_render_test
  renderer_test.cc
  episode_video_test.cc
)
# the support library pulls in every module; drop the shared libraries these
# tests never call (libtorch alone costs a second of start-up per test)
target_link_options(aro_render_test PRIVATE -Wl,--as-needed)
target_link_libraries(aro_render_test PRIVATE aro_render aro_video aro_test_support aro_test_main)
# each test runs in its own process (gtest_discover_tests), which matters:
# MuJoCo binds its GL functions to one platform library per process
gtest_discover_tests(aro_render_test PROPERTIES LABELS unit
                     ENVIRONMENT "ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets")
