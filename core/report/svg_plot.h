// Line plots as inline SVG for the HTML report: the axes of plot_scale.h
// (ticks with values, a light grid, labels in the margins), the axis titles
// with their units, and a legend when several lines share the plot.
#ifndef ARO_CORE_REPORT_SVG_PLOT_H_
#define ARO_CORE_REPORT_SVG_PLOT_H_

#include <string>
#include <vector>

#include "core/report/plot_scale.h"

namespace aro {

struct SvgPlotOptions {
  std::string title;
  std::string x_title = "env steps";
  AxisUnit x_unit = AxisUnit::kSteps;
  int width = 560, height = 220;
  bool markers = false;  // a dot at every point (few points: iterations)
  // the y axis spans [0, 1] whatever the values (task_score: all at 1.0
  // would otherwise span -0.5..1.5)
  bool y_unit_interval = false;
};

// An <svg> element; "no data" text when no line has a point.
std::string SvgLinePlot(const std::vector<PlotLine>& lines, const SvgPlotOptions& options);

// `text` with &, <, >, " escaped for HTML and SVG.
std::string HtmlEscape(const std::string& text);

// A colour of a fixed palette for the i-th line (0xAABBGGRR).
unsigned int PaletteColor(int i);

}  // namespace aro

#endif  // ARO_CORE_REPORT_SVG_PLOT_H_
