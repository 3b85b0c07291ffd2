# aro_codegen: screening, compiling, loading and sandboxed smoke tests of
# generated reward and evaluation code; the worker-process API.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SECCOMP REQUIRED IMPORTED_TARGET libseccomp)

add_library(aro_codegen STATIC
  screen.cc
  compiler.cc
  sandbox.cc
  worker.cc
  loader.cc
  episode_view.cc
  read_only_guard.cc
  smoke.cc
)
target_include_directories(aro_codegen PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_codegen
  PUBLIC aro_sim aro_common aro_protocol nlohmann_json::nlohmann_json mujoco::mujoco
  PRIVATE PkgConfig::SECCOMP ${CMAKE_DL_LIBS})
target_compile_options(aro_codegen PRIVATE -Wall -Wextra)

# the lean smoke-test child (lands next to aro in the build folder)
add_executable(aro_smoke_worker smoke_worker_main.cc)
target_link_libraries(aro_smoke_worker PRIVATE aro_codegen)
target_compile_options(aro_smoke_worker PRIVATE -Wall -Wextra)
