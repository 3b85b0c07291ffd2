add_library(aro_sim STATIC
  robots/registry.cc
  robots/hopper.cc
  robots/half_cheetah.cc
  robots/humanoid.cc
  robots/generic.cc
  robots/robot_util.cc
  env.cc
  step_data_builder.cc
  episode.cc
  rollout.cc
  describe.cc
  physics_facts.cc
)
target_include_directories(aro_sim PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_sim PUBLIC aro_common aro_protocol mujoco::mujoco PRIVATE Eigen3::Eigen)
target_compile_options(aro_sim PRIVATE -Wall -Wextra)
