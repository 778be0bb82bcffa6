// A small SVG plotting module for the evaluator's figures (issue 5: "one way for all plots"):
// panels with axes, ticks, units in the axis labels, a legend, lines, points, ellipses and a
// density layer. Pure: builds a string; the caller writes the file.
#pragma once

#include <string>
#include <vector>

namespace l2f::evaluator::plot {

// A polyline in data units.
struct Line {
  std::string label;  // legend entry; empty: none
  std::vector<double> x, y;
  std::string color = "#1f77b4";
  double width_px = 1.5;
  bool dashed = false;
  double opacity = 1.0;
};

// Filled circles in data units.
struct Points {
  std::string label;
  std::vector<double> x, y;
  std::string color = "#1f77b4";
  double radius_px = 3.5;
};

// An ellipse in data units: centre, semi-axes and the angle of the first axis from +x [rad].
struct Ellipse {
  std::string label;
  double cx = 0, cy = 0, rx = 1, ry = 1, angle_rad = 0;
  std::string color = "#1f77b4";
  double width_px = 1.5;
};

// A grid of non-negative values shown as cells whose opacity grows with the value.
struct Density {
  std::string label;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  int nx = 0, ny = 0;
  // values[iy * nx + ix], iy = 0 at y_min, ix = 0 at x_min.
  std::vector<double> values;
  std::string color = "#444444";
};

struct Panel {
  std::string title, x_label, y_label;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  // Same scale on both axes (xy-plane plots).
  bool equal_aspect = false;
  std::vector<Density> densities;
  std::vector<Line> lines;
  std::vector<Ellipse> ellipses;
  std::vector<Points> points;
  bool legend = true;
};

struct Figure {
  std::string title;
  int columns = 1;
  double panel_width_px = 460;
  double panel_height_px = 380;
  std::vector<Panel> panels;
};

// About `target` round tick values (1, 2, 5 x 10^k steps) inside [lo, hi].
std::vector<double> nice_ticks(double lo, double hi, int target = 6);
// A tick label with as many decimals as the step needs ("0.25", "-1", "10").
std::string format_tick(double value, double step);
// Escapes & < > " ' for XML text and attributes.
std::string xml_escape(const std::string& text);
// The one-sigma (times `scale`) ellipse of a 2-D covariance (var x, cov xy, var y).
Ellipse covariance_ellipse(double cx, double cy, double var_x, double cov_xy, double var_y, double scale = 1.0);
// A standalone SVG document (UTF-8, with width, height and viewBox). Throws
// std::invalid_argument on an empty axis range or a density whose value count is not nx * ny.
std::string render_svg(const Figure& figure);

// Distinguishable colours for up to 10 series (then they repeat); none of them grey, which
// the reports keep for baselines and guides.
const std::string& palette(std::size_t index);

}  // namespace l2f::evaluator::plot
