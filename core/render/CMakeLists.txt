# aro_render: the only place for GL contexts and mjr_* calls. libEGL and
# libOSMesa are opened with dlopen at run time (see gl_context.h), so only
# their headers are needed here and the binary starts where one is missing.
add_library(aro_render STATIC
  gl_context.cc
  renderer.cc
  episode_video.cc
)
target_include_directories(aro_render PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_render PUBLIC aro_common aro_sim aro_video mujoco::mujoco
                      PRIVATE ${CMAKE_DL_LIBS})
target_compile_options(aro_render PRIVATE -Wall -Wextra)
