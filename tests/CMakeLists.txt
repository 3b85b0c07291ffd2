find_package(GTest REQUIRED)
include(GoogleTest)

# support library: models from strings, a MuJoCo warning and error guard
add_library(aro_test_support STATIC support/test_support.cc)
target_include_directories(aro_test_support PUBLIC ${CMAKE_SOURCE_DIR})
# only the light parts: a test binary that links LibTorch pays ~1-3 s per start
target_link_libraries(aro_test_support PUBLIC aro_common aro_sim GTest::gtest)
target_compile_definitions(aro_test_support PRIVATE ARO_EXE_PATH="${CMAKE_BINARY_DIR}/aro")
# main of the test executables without their own: any MuJoCo warning or
# error fails the test (binaries with their own main call InstallMujocoGuard)
add_library(aro_test_main STATIC support/test_main.cc)
target_link_libraries(aro_test_main PUBLIC aro_test_support)

# a small run directory written through the run store (GUI and report tests)
add_library(aro_test_fixture STATIC support/fixture_run.cc)
target_link_libraries(aro_test_fixture PUBLIC aro_loop aro_rl aro_run aro_video aro_sim aro_test_support)

# one gtest executable per area, mirroring core/
foreach(area common protocol sim codegen rl llm run video render report loop ui app slurm)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
