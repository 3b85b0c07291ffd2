# The workbench's tests: the run model, every panel in a headless ImGui
# frame, the loop controller (pause at a safe point), and the real app under
# Xvfb taking screenshots into build/screenshots/.
if(NOT TARGET aro_ui)
  return()  # built without the GUI (ARO_BUILD_GUI=OFF)
endif()
add_executable(aro_ui_test
  test_main.cc
  run_model_test.cc
  panels_test.cc
  controller_test.cc
  jobs_test.cc
  screenshot_test.cc
  gui_drive_test.cc
  input_trickle_test.cc
)
target_link_libraries(aro_ui_test PRIVATE aro_ui aro_test_fixture aro_test_support GTest::gtest)
# loops started by the controller tests run aro_worker; the fixture's code is
# checked by the smoke worker
add_dependencies(aro_ui_test aro_worker aro_smoke_worker)
# IM_ASSERT (inlined from imgui.h) stays on in Release builds, as it is in
# Debian's libimgui.a
target_compile_options(aro_ui_test PRIVATE -UNDEBUG)
target_compile_definitions(aro_ui_test PRIVATE
  ARO_SCREENSHOT_DIR="${CMAKE_BINARY_DIR}/screenshots")
set(ARO_UI_TEST_ENV "ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets;OMP_NUM_THREADS=1")
gtest_discover_tests(aro_ui_test TEST_FILTER "-GuiScreenshots.*:GuiDrive.*"
                     PROPERTIES LABELS unit ENVIRONMENT "${ARO_UI_TEST_ENV}")
gtest_discover_tests(aro_ui_test TEST_FILTER "GuiScreenshots.*:GuiDrive.*"
                     PROPERTIES LABELS gui ENVIRONMENT "${ARO_UI_TEST_ENV}")
