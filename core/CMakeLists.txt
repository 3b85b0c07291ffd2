# aro_core and its parts never link GLFW or ImGui. LibTorch, libcurl and
# FFmpeg are linked PRIVATE behind headers that do not include them.
# Each module owns its CMakeLists.txt; a module that is not written yet is
# simply absent.
foreach(module common protocol sim codegen rl llm run video render loop report)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

# umbrella target for the executable and the tests
add_library(aro_core INTERFACE)
foreach(module common protocol sim codegen rl llm run video render loop report)
  if(TARGET aro_${module})
    target_link_libraries(aro_core INTERFACE aro_${module})
  endif()
endforeach()
