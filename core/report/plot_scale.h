// The axes of a line plot, computed once for the workbench (ImGui draw
// lists) and the HTML report (SVG): the data range, "nice" ticks (1, 2 or 5
// times a power of ten) with labels in the axis's unit, and where the tick
// labels go. Labels live in margins outside the plotting area, so they never
// sit on a curve.
#ifndef ARO_CORE_REPORT_PLOT_SCALE_H_
#define ARO_CORE_REPORT_PLOT_SCALE_H_

#include <string>
#include <vector>

#include "core/report/training_curves.h"

namespace aro {

// how tick values read: 12000 env steps as "12k", 1.5e6 as "1.5M"; a
// count (iterations) in whole numbers; anything else in as few digits as
// the tick spacing needs
enum class AxisUnit { kValue, kSteps, kCount };

struct AxisTicks {
  double lo = 0, hi = 1;        // the axis range: the data widened to whole ticks
  double step = 1;              // spacing of the ticks
  std::vector<double> values;   // from lo to hi
  std::vector<std::string> labels;
};

// About `target` ticks (at least 2) covering [lo, hi]. A flat range widens
// to lo - 0.5 .. lo + 0.5 first (counts: to a range of one).
AxisTicks NiceTicks(double lo, double hi, int target, AxisUnit unit);

// One tick's label: `step` says how many digits matter.
std::string FormatTick(double value, double step, AxisUnit unit);

struct PlotLine {
  const Series* series = nullptr;
  std::string label;
  unsigned int rgba = 0xff3b82f6;  // 0xAABBGGRR, as ImGui's IM_COL32 packs it
};

// The plot's axes from the finite points of every line (x ticks in `x_unit`).
struct PlotScale {
  bool has_data = false;
  AxisTicks x, y;
};
PlotScale ScaleForLines(const std::vector<PlotLine>& lines, AxisUnit x_unit, int x_ticks = 5,
                        int y_ticks = 4);

// Rectangles in pixels, y down, for a plot of `width` x `height`: the
// plotting area inside margins wide enough for the tick labels (`char_w`,
// `line_h`: the font's advance and height) and for a legend line on top.
struct Rect {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool Contains(double x, double y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
  bool Overlaps(const Rect& o) const { return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1; }
};
struct TickLabel {
  Rect box;  // where the text goes
  std::string text;
};
struct PlotLayout {
  Rect area;                     // curves and grid lines
  std::vector<TickLabel> x_labels, y_labels;
  std::vector<double> x_grid, y_grid;  // pixel positions of the ticks
  double ToX(double x) const;
  double ToY(double y) const;
  double x_lo = 0, x_hi = 1, y_lo = 0, y_hi = 1;
};
PlotLayout LayOutPlot(const PlotScale& scale, double width, double height, double char_w,
                      double line_h, bool legend);

}  // namespace aro

#endif  // ARO_CORE_REPORT_PLOT_SCALE_H_
