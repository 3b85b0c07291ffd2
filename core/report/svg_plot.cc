#include "core/report/svg_plot.h"

#include <cmath>

#include <fmt/format.h>

namespace aro {

namespace {

constexpr double kCharW = 6.6, kLineH = 13;  // 11 px sans-serif

std::string Css(unsigned int rgba) {
  return fmt::format("#{:02x}{:02x}{:02x}", rgba & 0xff, (rgba >> 8) & 0xff, (rgba >> 16) & 0xff);
}

void AppendLegend(const std::vector<PlotLine>& lines, const PlotLayout& p, std::string* svg) {
  double x = p.area.x0;
  for (const PlotLine& l : lines) {
    if (l.series == nullptr || l.series->empty()) continue;
    *svg += fmt::format(R"(<rect x="{:.1f}" y="2" width="10" height="10" fill="{}"/>)", x, Css(l.rgba));
    *svg += fmt::format(R"(<text x="{:.1f}" y="11">{}</text>)", x + 14, HtmlEscape(l.label));
    x += 14 + l.label.size() * kCharW + 12;
  }
}

void AppendLine(const PlotLine& l, const PlotLayout& p, bool markers, std::string* svg) {
  std::string points;
  const Series& s = *l.series;
  // about one point per pixel column is all a line can show
  const size_t stride = std::max<size_t>(1, s.x.size() / 600);
  for (size_t i = 0; i < s.x.size(); i += stride) {
    if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
    points += fmt::format("{:.1f},{:.1f} ", p.ToX(s.x[i]), p.ToY(s.y[i]));
    if (markers)
      *svg += fmt::format(R"(<circle cx="{:.1f}" cy="{:.1f}" r="3" fill="{}"/>)", p.ToX(s.x[i]),
                          p.ToY(s.y[i]), Css(l.rgba));
  }
  *svg += fmt::format(R"(<polyline fill="none" stroke="{}" stroke-width="1.5" points="{}"><title>{}</title></polyline>)",
                      Css(l.rgba), points, HtmlEscape(l.label));
}

}  // namespace

std::string HtmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

unsigned int PaletteColor(int i) {
  static const unsigned int kPalette[] = {0xfff6823b, 0xff0b9ef5, 0xff5ec522, 0xff4444ef,
                                          0xfff65c8b, 0xff9d9d14, 0xff9948ec, 0xff8b8b8b};
  return kPalette[static_cast<unsigned>(i) % 8];
}

std::string SvgLinePlot(const std::vector<PlotLine>& lines, const SvgPlotOptions& o) {
  PlotScale scale = ScaleForLines(lines, o.x_unit);
  if (o.y_unit_interval && scale.has_data) scale.y = NiceTicks(0.0, 1.0, 4, AxisUnit::kValue);
  // room below the tick labels for the x axis title
  const double plot_h = o.height - kLineH - 2;
  std::string svg = fmt::format(
      R"(<svg class="plot" width="{0}" height="{1}" viewBox="0 0 {0} {1}" font-family="sans-serif" font-size="11"><title>{2}</title>)",
      o.width, o.height, HtmlEscape(o.title));
  if (!scale.has_data) {
    svg += fmt::format(R"(<text x="8" y="20" fill="#888">{}: no data</text></svg>)", HtmlEscape(o.title));
    return svg;
  }
  const PlotLayout p = LayOutPlot(scale, o.width, plot_h, kCharW, kLineH, true);
  svg += fmt::format(R"(<rect x="{:.1f}" y="{:.1f}" width="{:.1f}" height="{:.1f}" fill="#fbfbfd" stroke="#c8c8d0"/>)",
                     p.area.x0, p.area.y0, p.area.x1 - p.area.x0, p.area.y1 - p.area.y0);
  for (double y : p.y_grid)
    svg += fmt::format(R"(<line x1="{:.1f}" x2="{:.1f}" y1="{:.1f}" y2="{:.1f}" stroke="#e6e6ec"/>)", p.area.x0, p.area.x1, y, y);
  for (double x : p.x_grid)
    svg += fmt::format(R"(<line x1="{:.1f}" x2="{:.1f}" y1="{:.1f}" y2="{:.1f}" stroke="#e6e6ec"/>)", x, x, p.area.y0, p.area.y1);
  if (p.y_lo < 0 && p.y_hi > 0)
    svg += fmt::format(R"(<line x1="{:.1f}" x2="{:.1f}" y1="{:.1f}" y2="{:.1f}" stroke="#a0a0aa"/>)", p.area.x0, p.area.x1, p.ToY(0), p.ToY(0));
  for (const TickLabel& t : p.y_labels)
    svg += fmt::format(R"(<text class="tick" x="{:.1f}" y="{:.1f}" text-anchor="end">{}</text>)", t.box.x1, t.box.y1 - 3, t.text);
  for (const TickLabel& t : p.x_labels)
    svg += fmt::format(R"(<text class="tick" x="{:.1f}" y="{:.1f}" text-anchor="middle">{}</text>)", (t.box.x0 + t.box.x1) / 2, t.box.y1 - 2, t.text);
  svg += fmt::format(R"(<text x="{:.1f}" y="{}" text-anchor="middle" fill="#555">{}</text>)",
                     (p.area.x0 + p.area.x1) / 2, o.height - 3, HtmlEscape(o.x_title));
  for (const PlotLine& l : lines)
    if (l.series != nullptr && !l.series->empty()) AppendLine(l, p, o.markers, &svg);
  AppendLegend(lines, p, &svg);
  return svg + "</svg>";
}

}  // namespace aro
