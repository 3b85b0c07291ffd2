find_package(Torch REQUIRED)
add_executable(aro_rl_test
  rl_unit_test.cc
  sac_autograd_test.cc
  trainer_test.cc
  event_file_test.cc
  relabel_test.cc
  bf16_matmul_test.cc
)
# torch only for the autograd reference in sac_autograd_test.cc, the event
# proto for reading TensorBoard files back in event_file_test.cc
target_link_libraries(aro_rl_test PRIVATE aro_rl aro_test_support aro_test_main torch
                      aro_tb_proto)
target_compile_options(aro_rl_test PRIVATE -Wall -Wextra)
add_dependencies(aro_rl_test aro_tb_proto_py)
target_compile_definitions(aro_rl_test PRIVATE ARO_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                           ARO_TB_PROTO_PY_DIR="${CMAKE_BINARY_DIR}/core/rl")
# all fast: the point-mass learning test takes about 4 s
# a loaded machine (a build beside it) can take over the default 5 s to list the tests
gtest_discover_tests(aro_rl_test PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
