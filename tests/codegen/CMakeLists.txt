# the test binary is its own worker: main() dispatches `worker smoke|ping`
# to the child entry, so exec-mode workers need no aro executable
add_executable(aro_codegen_test codegen_test.cc)
target_link_libraries(aro_codegen_test PRIVATE aro_test_support aro_codegen GTest::gtest)
target_compile_options(aro_codegen_test PRIVATE -Wall -Wextra)
gtest_discover_tests(aro_codegen_test PROPERTIES LABELS unit DISCOVERY_TIMEOUT 30)
add_dependencies(aro_codegen_test aro_smoke_worker)
