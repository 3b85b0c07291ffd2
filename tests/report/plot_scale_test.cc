// Plot axes: nice ticks with readable labels, and labels that never sit in
// the area where curves are drawn.
#include <gtest/gtest.h>

#include "core/report/plot_scale.h"
#include "core/report/svg_plot.h"

namespace aro {
namespace {

TEST(PlotScaleTest, TicksAreRoundAndCoverTheData) {
  // the range the old label printed over the curve: "-1.03 .. -0.008936"
  AxisTicks t = NiceTicks(-1.03, -0.008936, 4, AxisUnit::kValue);
  EXPECT_LE(t.lo, -1.03);
  EXPECT_GE(t.hi, -0.008936);
  EXPECT_DOUBLE_EQ(t.step, 0.5);
  EXPECT_EQ(t.labels, (std::vector<std::string>{"-1.5", "-1.0", "-0.5", "0.0"}));
  AxisTicks steps = NiceTicks(0, 30000, 5, AxisUnit::kSteps);
  EXPECT_EQ(steps.labels, (std::vector<std::string>{"0", "10k", "20k", "30k"}));
  EXPECT_EQ(NiceTicks(1000, 3000, 4, AxisUnit::kSteps).labels,
            (std::vector<std::string>{"1.0k", "1.5k", "2.0k", "2.5k", "3.0k"}));
  EXPECT_EQ(NiceTicks(0, 2.4e6, 3, AxisUnit::kSteps).labels.back(), "3M");
  // a flat series still gets an axis; iterations count in whole numbers
  AxisTicks flat = NiceTicks(0.42, 0.42, 4, AxisUnit::kValue);
  EXPECT_LT(flat.lo, 0.42);
  EXPECT_GT(flat.hi, 0.42);
  EXPECT_EQ(NiceTicks(0, 2, 5, AxisUnit::kCount).labels, (std::vector<std::string>{"0", "1", "2"}));
  EXPECT_EQ(FormatTick(-1e-17, 0.1, AxisUnit::kValue), "0.0");
}

TEST(PlotScaleTest, LabelsStayOutOfThePlottingArea) {
  Series s;
  for (int i = 0; i <= 100; ++i) s.Add(i * 300, -1.03 + i * 0.01);
  const std::vector<PlotLine> lines = {{&s, "return", 0xff0000ff}};
  for (double width : {120.0, 300.0, 900.0}) {
    PlotScale scale = ScaleForLines(lines, AxisUnit::kSteps);
    ASSERT_TRUE(scale.has_data);
    PlotLayout p = LayOutPlot(scale, width, 160, 7, 13, /*legend=*/true);
    EXPECT_FALSE(p.y_labels.empty());
    EXPECT_FALSE(p.x_labels.empty());
    for (const auto* labels : {&p.x_labels, &p.y_labels})
      for (const TickLabel& l : *labels) EXPECT_FALSE(l.box.Overlaps(p.area)) << l.text << " at width " << width;
    for (size_t i = 1; i < p.x_labels.size(); ++i)
      EXPECT_LE(p.x_labels[i - 1].box.x1, p.x_labels[i].box.x0) << "x labels overlap at width " << width;
    // every point maps inside the area
    for (size_t i = 0; i < s.x.size(); ++i) EXPECT_TRUE(p.area.Contains(p.ToX(s.x[i]), p.ToY(s.y[i])));
  }
}

TEST(PlotScaleTest, SvgHasTicksGridAndALegendForSeveralLines) {
  Series a, b;
  for (int i = 0; i < 10; ++i) a.Add(i * 1000, i), b.Add(i * 1000, 2 * i);
  SvgPlotOptions o;
  o.title = "return";
  std::string svg = SvgLinePlot({{&a, "candidate 0", PaletteColor(0)}, {&b, "candidate 1", PaletteColor(1)}}, o);
  EXPECT_NE(svg.find(">candidate 0</text>"), std::string::npos);
  EXPECT_NE(svg.find(">candidate 1</text>"), std::string::npos);
  EXPECT_NE(svg.find(">8k</text>"), std::string::npos);
  EXPECT_NE(svg.find(">env steps</text>"), std::string::npos);
  EXPECT_EQ(svg.find("http"), std::string::npos);
  EXPECT_NE(SvgLinePlot({}, o).find("no data"), std::string::npos);
}

// A task_score chart spans [0, 1]: candidates all at 1.0 drew an axis past
// 1 (to 1.5) in the HTML report
TEST(PlotScaleTest, AUnitIntervalAxisSpansZeroToOne) {
  Series s;
  s.Add(0, 1.0), s.Add(1, 1.0);
  SvgPlotOptions o;
  o.x_unit = AxisUnit::kCount;
  const std::string loose = SvgLinePlot({{&s, "candidate 0", PaletteColor(0)}}, o);
  EXPECT_NE(loose.find(">1.5</text>"), std::string::npos) << "the fit this option exists for";
  o.y_unit_interval = true;
  const std::string svg = SvgLinePlot({{&s, "candidate 0", PaletteColor(0)}}, o);
  EXPECT_EQ(svg.find(">1.5</text>"), std::string::npos) << svg;
  EXPECT_NE(svg.find(">0.0</text>"), std::string::npos) << svg;
  EXPECT_NE(svg.find(">1.0</text>"), std::string::npos) << svg;
}

}  // namespace
}  // namespace aro
