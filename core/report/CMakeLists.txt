# aro_report: what people look at outside the workbench and inside it alike:
# training curves read from a run, plot axes (ticks, labels), SVG plots, line
# diffs, and the self-contained HTML report of a run or a task table.
find_path(DTL_INCLUDE_DIR dtl/dtl.hpp REQUIRED)
add_library(aro_report STATIC
  training_curves.cc
  plot_scale.cc
  svg_plot.cc
  text_diff.cc
  html_report.cc
)
target_include_directories(aro_report PUBLIC ${CMAKE_SOURCE_DIR} PRIVATE ${DTL_INCLUDE_DIR})
target_link_libraries(aro_report PUBLIC aro_run aro_common nlohmann_json::nlohmann_json
                      PRIVATE aro_video fmt::fmt)
target_compile_options(aro_report PRIVATE -Wall -Wextra)
