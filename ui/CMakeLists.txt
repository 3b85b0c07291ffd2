# aro_ui: the workbench, the only code that links GLFW and Dear ImGui.
# Debian's libimgui-dev 1.86 is a prebuilt static library that already holds
# the GLFW and OpenGL3 backends (imgui_impl_glfw.o, imgui_impl_opengl3.o)
# and imgui_stdlib; it is compiled with assertions on.
find_package(glfw3 3.3 REQUIRED)
find_package(OpenGL REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui>=1.86)

add_library(aro_ui STATIC
  run_model.cc
  loop_controller.cc
  jobs.cc
  workbench.cc
  panels.cc
  rollout_renderer.cc
  app.cc
)
target_include_directories(aro_ui PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_ui
  PUBLIC aro_report aro_loop aro_render aro_video aro_sim aro_llm aro_codegen PkgConfig::IMGUI
  PRIVATE glfw OpenGL::GL ${CMAKE_DL_LIBS})
target_compile_options(aro_ui PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
