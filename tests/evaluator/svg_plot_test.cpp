// The SVG plotting module: ticks, labels, escaping, covariance ellipses, clipping, and
// well-formed documents with axes, labels and legend.
#include "l2f/evaluator/svg_plot.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <regex>

#include "xml_check.hpp"

namespace l2f::evaluator::plot {
namespace {

TEST(NiceTicks, RoundStepsInsideTheRange) {
  const auto t = nice_ticks(-0.65, 0.65, 6);
  ASSERT_FALSE(t.empty());
  EXPECT_GE(t.front(), -0.65);
  EXPECT_LE(t.back(), 0.65);
  const double step = t[1] - t[0];
  EXPECT_NEAR(step, 0.25, 1e-12) << "1.3 / 6 rounds up to 0.25";
  EXPECT_NE(std::find(t.begin(), t.end(), 0.0), t.end()) << "zero is a tick and exactly 0";
  const auto u = nice_ticks(0, 32, 6);
  EXPECT_NEAR(u[1] - u[0], 10.0, 1e-12) << "32 / 6 = 5.3 rounds up to 10";
  EXPECT_TRUE(nice_ticks(1, 1).empty()) << "empty range";
}

TEST(FormatTick, DecimalsFollowTheStep) {
  EXPECT_EQ(format_tick(0.5, 0.25), "0.50");
  EXPECT_EQ(format_tick(-0.25, 0.25), "-0.25");
  EXPECT_EQ(format_tick(10, 10), "10");
  EXPECT_EQ(format_tick(-1e-17, 0.5), "0.0") << "no negative zero";
  EXPECT_EQ(format_tick(0.02, 0.02), "0.02");
}

TEST(XmlEscape, EscapesTheFiveCharacters) {
  EXPECT_EQ(xml_escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&apos;");
  EXPECT_EQ(xml_escape("||p - p_ref|| [m]"), "||p - p_ref|| [m]");
}

TEST(CovarianceEllipse, AxisAlignedAndRotated) {
  const auto a = covariance_ellipse(0.1, -0.2, 0.04, 0.0, 0.01);
  EXPECT_NEAR(a.rx, 0.2, 1e-12);
  EXPECT_NEAR(a.ry, 0.1, 1e-12);
  EXPECT_NEAR(a.angle_rad, 0.0, 1e-12);
  EXPECT_EQ(a.cx, 0.1);
  // Variance 0.05 along (1, 1) / sqrt 2 and 0.01 across: var x = var y = 0.03, cov = 0.02.
  const auto b = covariance_ellipse(0, 0, 0.03, 0.02, 0.03, 2.0);
  EXPECT_NEAR(b.rx, 2 * std::sqrt(0.05), 1e-12);
  EXPECT_NEAR(b.ry, 2 * std::sqrt(0.01), 1e-12);
  EXPECT_NEAR(b.angle_rad, std::numbers::pi / 4, 1e-12);
}

Figure sample_figure() {
  Figure f;
  f.title = "A & B <test>";
  f.columns = 2;
  Panel p;
  p.title = "xy";
  p.x_label = "x [m]";
  p.y_label = "y [m]";
  p.x_min = -1;
  p.x_max = 1;
  p.y_min = -1;
  p.y_max = 1;
  p.equal_aspect = true;
  Line l;
  l.label = "line";
  // Leaves the range at x = 1 and comes back: two visible runs.
  l.x = {-2, 0, 0.5, 3, 0.5};
  l.y = {0, 0, 0.5, 0.5, 0};
  p.lines.push_back(l);
  Points pts;
  pts.label = "points";
  pts.x = {0, 5};
  pts.y = {0, 0};
  p.points.push_back(pts);
  Ellipse e;
  e.label = "ellipse";
  p.ellipses.push_back(e);
  Density d;
  d.label = "density";
  d.x_min = d.y_min = -1;
  d.x_max = d.y_max = 1;
  d.nx = d.ny = 2;
  d.values = {0, 1, 2, 4};
  p.densities.push_back(d);
  f.panels.push_back(p);
  Panel q = p;
  q.title = "second";
  q.equal_aspect = false;
  q.legend = false;
  f.panels.push_back(q);
  return f;
}

TEST(RenderSvg, WellFormedWithAxesLabelsAndLegend) {
  const std::string svg = render_svg(sample_figure());
  const auto xml = l2f::test::check_xml(svg);
  ASSERT_EQ(xml.error, "") << svg.substr(0, 2000);
  EXPECT_EQ(xml.root, "svg");
  EXPECT_EQ(xml.element_counts.at("g") >= 2, true);
  EXPECT_EQ(xml.element_counts.at("polyline"), 4) << "one line, cut into 2 visible runs, in 2 panels";
  EXPECT_EQ(xml.element_counts.at("circle"), 2 + 1) << "points outside the range are left out; 1 legend dot";
  auto has_text = [&](const std::string& t) {
    return std::find(xml.texts.begin(), xml.texts.end(), t) != xml.texts.end();
  };
  EXPECT_TRUE(has_text("x [m]"));
  EXPECT_TRUE(has_text("y [m]"));
  EXPECT_TRUE(has_text("A &amp; B &lt;test&gt;")) << "title escaped";
  for (const char* legend : {"line", "points", "ellipse", "density"}) EXPECT_TRUE(has_text(legend)) << legend;
  EXPECT_TRUE(has_text("0.0")) << "a tick label";
}

TEST(RenderSvg, ClippedLinesStayInsideThePlotArea) {
  Figure f;
  Panel p;
  p.x_min = 0;
  p.x_max = 1;
  p.y_min = 0;
  p.y_max = 1;
  p.legend = false;
  Line l;
  l.x = {-10, 10};
  l.y = {0.5, 0.5};
  p.lines.push_back(l);
  f.panels.push_back(p);
  const std::string svg = render_svg(f);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(svg, m, std::regex("points=\"([-0-9.]+),([-0-9.]+) ([-0-9.]+),([-0-9.]+)\"")));
  // The plot area spans x in [62, 460 - 16] px.
  EXPECT_NEAR(std::stod(m[1]), 62.0, 0.01);
  EXPECT_NEAR(std::stod(m[3]), 460.0 - 16.0, 0.01);
  EXPECT_NEAR(std::stod(m[2]), std::stod(m[4]), 1e-9);
}

TEST(RenderSvg, BadInputIsAClearError) {
  Figure f = sample_figure();
  f.panels[0].densities[0].values.pop_back();
  EXPECT_THROW(render_svg(f), std::invalid_argument);
  Figure g = sample_figure();
  g.panels[1].x_max = g.panels[1].x_min;
  EXPECT_THROW(render_svg(g), std::invalid_argument);
}

}  // namespace
}  // namespace l2f::evaluator::plot
