# the Slurm backend against a real single-node cluster: a fixture starts
# scripts/slurm-local before these tests and stops it after them
add_executable(aro_slurm_test slurm_test.cc)
target_link_libraries(aro_slurm_test PRIVATE aro_loop aro_test_support aro_test_main Threads::Threads)
add_dependencies(aro_slurm_test aro aro_worker aro_smoke_worker)

add_test(NAME slurm_local_start COMMAND ${CMAKE_SOURCE_DIR}/scripts/slurm-local start)
set_tests_properties(slurm_local_start PROPERTIES FIXTURES_SETUP slurm_cluster LABELS slurm
                     RESOURCE_LOCK slurm TIMEOUT 120)
add_test(NAME slurm_local_stop COMMAND ${CMAKE_SOURCE_DIR}/scripts/slurm-local stop)
set_tests_properties(slurm_local_stop PROPERTIES FIXTURES_CLEANUP slurm_cluster LABELS slurm
                     RESOURCE_LOCK slurm TIMEOUT 120)
# one at a time: they share the cluster's two CPUs
gtest_discover_tests(aro_slurm_test PROPERTIES LABELS slurm TIMEOUT 300
                     FIXTURES_REQUIRED slurm_cluster RESOURCE_LOCK slurm
                     ENVIRONMENT "ARO_EXE=${CMAKE_BINARY_DIR}/aro;ARO_ASSETS=${CMAKE_SOURCE_DIR}/assets"
                     DISCOVERY_TIMEOUT 60)
