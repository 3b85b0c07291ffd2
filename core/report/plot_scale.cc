#include "core/report/plot_scale.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace aro {

namespace {

// 1, 2 or 5 times a power of ten, at least `raw`
double NiceStep(double raw) {
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * power >= raw * (1 - 1e-9)) return m * power;
  return 10 * power;
}

// digits after the point that a spacing of `step` needs
int Decimals(double step) {
  if (step <= 0 || !std::isfinite(step)) return 0;
  return std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
}

}  // namespace

std::string FormatTick(double value, double step, AxisUnit unit) {
  if (std::fabs(value) < step * 1e-6) value = 0;  // no "-0" or 1e-17
  if (unit == AxisUnit::kSteps && (std::fabs(step) >= 1000 || std::fabs(value) >= 1000)) {
    if (value == 0) return "0";
    const bool mega = std::fabs(step) >= 1e6 || std::fabs(value) >= 1e6;
    const double scale = mega ? 1e6 : 1e3;
    return fmt::format("{:.{}f}{}", value / scale, Decimals(step / scale), mega ? "M" : "k");
  }
  if (unit != AxisUnit::kValue) return fmt::format("{:.0f}", value);
  if (std::fabs(value) >= 1e5 || (step < 1e-4 && value != 0)) return fmt::format("{:.2g}", value);
  return fmt::format("{:.{}f}", value, Decimals(step));
}

AxisTicks NiceTicks(double lo, double hi, int target, AxisUnit unit) {
  AxisTicks t;
  if (!std::isfinite(lo) || !std::isfinite(hi)) lo = 0, hi = 1;
  if (lo > hi) std::swap(lo, hi);
  if (hi - lo < 1e-12 * std::max(1.0, std::fabs(lo))) {
    lo -= 0.5;
    hi += 0.5;
  }
  double step = NiceStep((hi - lo) / std::max(1, target));
  if (unit != AxisUnit::kValue) step = std::max(step, 1.0);
  t.step = step;
  t.lo = std::floor(lo / step + 1e-9) * step;
  t.hi = std::ceil(hi / step - 1e-9) * step;
  for (double v = t.lo; v <= t.hi + step * 1e-6; v += step) {
    t.values.push_back(v);
    t.labels.push_back(FormatTick(v, step, unit));
  }
  return t;
}

PlotScale ScaleForLines(const std::vector<PlotLine>& lines, AxisUnit x_unit, int x_ticks,
                        int y_ticks) {
  PlotScale scale;
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const PlotLine& l : lines) {
    if (l.series == nullptr) continue;
    for (size_t i = 0; i < l.series->x.size(); ++i) {
      const double x = l.series->x[i], y = l.series->y[i];
      if (!std::isfinite(x) || !std::isfinite(y)) continue;
      x0 = std::min(x0, x), x1 = std::max(x1, x);
      y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
  }
  if (x0 > x1) return scale;
  scale.has_data = true;
  scale.x = NiceTicks(x0, x1, x_ticks, x_unit);
  scale.y = NiceTicks(y0, y1, y_ticks, AxisUnit::kValue);
  return scale;
}

double PlotLayout::ToX(double x) const {
  return area.x0 + (x - x_lo) / (x_hi - x_lo) * (area.x1 - area.x0);
}

double PlotLayout::ToY(double y) const {
  return area.y1 - (y - y_lo) / (y_hi - y_lo) * (area.y1 - area.y0);
}

PlotLayout LayOutPlot(const PlotScale& scale, double width, double height, double char_w,
                      double line_h, bool legend) {
  PlotLayout p;
  size_t widest = 1;
  for (const std::string& l : scale.y.labels) widest = std::max(widest, l.size());
  const double gap = std::max(2.0, char_w * 0.5);
  p.area = {widest * char_w + 2 * gap, legend ? line_h + gap : gap, width - gap - char_w,
            height - line_h - gap};
  if (p.area.x1 <= p.area.x0 + 1) p.area.x1 = p.area.x0 + 1;
  if (p.area.y1 <= p.area.y0 + 1) p.area.y1 = p.area.y0 + 1;
  p.x_lo = scale.x.lo, p.x_hi = scale.x.hi > scale.x.lo ? scale.x.hi : scale.x.lo + 1;
  p.y_lo = scale.y.lo, p.y_hi = scale.y.hi > scale.y.lo ? scale.y.hi : scale.y.lo + 1;
  for (size_t i = 0; i < scale.y.values.size(); ++i) {
    const double y = p.ToY(scale.y.values[i]);
    p.y_grid.push_back(y);
    const double w = scale.y.labels[i].size() * char_w;
    p.y_labels.push_back({{p.area.x0 - gap - w, y - line_h / 2, p.area.x0 - gap, y + line_h / 2},
                          scale.y.labels[i]});
  }
  // x labels centred under their tick, dropped where they would touch the
  // previous one (a narrow plot keeps every other tick's label)
  double last_right = -1e300;
  for (size_t i = 0; i < scale.x.values.size(); ++i) {
    const double x = p.ToX(scale.x.values[i]);
    p.x_grid.push_back(x);
    const double w = scale.x.labels[i].size() * char_w;
    Rect box{std::clamp(x - w / 2, 0.0, std::max(0.0, width - w)), p.area.y1 + gap * 0.5, 0, 0};
    box.x1 = box.x0 + w;
    box.y1 = box.y0 + line_h;
    if (box.x0 < last_right + char_w) continue;
    last_right = box.x1;
    p.x_labels.push_back({box, scale.x.labels[i]});
  }
  return p;
}

}  // namespace aro
