// SVG rendering of evaluator figures (see svg_plot.hpp).
#include "l2f/evaluator/svg_plot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace l2f::evaluator::plot {
namespace {

// Space around each panel's plot area [px].
constexpr double kMarginLeft = 62, kMarginRight = 16, kMarginTop = 30, kMarginBottom = 46, kLegendWidth = 175;
constexpr double kFigureTitleHeight = 34;
constexpr double kFontPx = 12;

std::string num(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.2f", v);
  return buffer;
}

// Maps data to pixels inside one panel's plot area.
struct Frame {
  double left, top, width, height;
  double x_min, x_max, y_min, y_max;
  double px(double x) const { return left + (x - x_min) / (x_max - x_min) * width; }
  double py(double y) const { return top + height - (y - y_min) / (y_max - y_min) * height; }
  bool inside(double x, double y) const { return x >= x_min && x <= x_max && y >= y_min && y <= y_max; }
};

// The parts of a polyline inside the frame, in pixels: each segment clipped to the data range
// (Liang and Barsky 1984); consecutive visible pieces join into one run. Non-finite points
// break the line.
std::vector<std::vector<std::array<double, 2>>> clipped_runs(const Frame& f, const std::vector<double>& xs,
                                                             const std::vector<double>& ys) {
  std::vector<std::vector<std::array<double, 2>>> runs;
  std::vector<std::array<double, 2>> run;
  auto flush = [&] {
    if (run.size() >= 2) runs.push_back(run);
    run.clear();
  };
  const std::size_t n = std::min(xs.size(), ys.size());
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double x0 = xs[i], y0 = ys[i], x1 = xs[i + 1], y1 = ys[i + 1];
    if (!std::isfinite(x0 + y0 + x1 + y1)) {
      flush();
      continue;
    }
    const double dx = x1 - x0, dy = y1 - y0;
    double t0 = 0, t1 = 1;
    bool visible = true;
    const double p[4] = {-dx, dx, -dy, dy};
    const double q[4] = {x0 - f.x_min, f.x_max - x0, y0 - f.y_min, f.y_max - y0};
    for (int k = 0; k < 4 && visible; ++k) {
      if (p[k] == 0) {
        if (q[k] < 0) visible = false;
      } else {
        const double t = q[k] / p[k];
        if (p[k] < 0)
          t0 = std::max(t0, t);
        else
          t1 = std::min(t1, t);
        if (t0 > t1) visible = false;
      }
    }
    if (!visible) {
      flush();
      continue;
    }
    const std::array<double, 2> a{f.px(x0 + t0 * dx), f.py(y0 + t0 * dy)}, b{f.px(x0 + t1 * dx), f.py(y0 + t1 * dy)};
    if (run.empty() || t0 > 0) {
      flush();
      run.push_back(a);
    }
    run.push_back(b);
    if (t1 < 1) flush();
  }
  flush();
  return runs;
}

// "#rrggbb" at `weight` over white, as "#rrggbb" (opaque cells print and render alike
// everywhere, unlike many overlapping translucent ones). Other colour forms come back as they are.
std::string blend_with_white(const std::string& color, double weight) {
  if (color.size() != 7 || color[0] != '#') return color;
  unsigned rgb = 0;
  if (std::sscanf(color.c_str() + 1, "%6x", &rgb) != 1) return color;
  const double w = std::clamp(weight, 0.0, 1.0);
  char buffer[8];
  const auto mix = [&](unsigned c) { return static_cast<unsigned>(std::lround(255.0 * (1 - w) + c * w)); };
  std::snprintf(buffer, sizeof buffer, "#%02x%02x%02x", mix((rgb >> 16) & 0xff), mix((rgb >> 8) & 0xff), mix(rgb & 0xff));
  return buffer;
}

struct LegendEntry {
  enum Kind { kLine, kPoint, kEllipse, kDensity } kind;
  std::string label, color;
  bool dashed = false;
};

void render_panel(std::ostringstream& out, const Panel& panel, double x0, double y0, double width, double height,
                  int index) {
  if (!(panel.x_max > panel.x_min) || !(panel.y_max > panel.y_min))
    throw std::invalid_argument("plot panel '" + panel.title + "': empty axis range");
  std::vector<LegendEntry> legend;
  if (panel.legend) {
    for (const auto& d : panel.densities)
      if (!d.label.empty()) legend.push_back({LegendEntry::kDensity, d.label, d.color});
    for (const auto& l : panel.lines)
      if (!l.label.empty()) legend.push_back({LegendEntry::kLine, l.label, l.color, l.dashed});
    for (const auto& e : panel.ellipses)
      if (!e.label.empty()) legend.push_back({LegendEntry::kEllipse, e.label, e.color});
    for (const auto& p : panel.points)
      if (!p.label.empty()) legend.push_back({LegendEntry::kPoint, p.label, p.color});
  }
  const double legend_width = legend.empty() ? 0 : kLegendWidth;
  Frame f{x0 + kMarginLeft,
          y0 + kMarginTop,
          width - kMarginLeft - kMarginRight - legend_width,
          height - kMarginTop - kMarginBottom,
          panel.x_min,
          panel.x_max,
          panel.y_min,
          panel.y_max};
  if (panel.equal_aspect) {
    // Shrink one side so that a metre is as long on both axes, centred in the space.
    const double sx = f.width / (f.x_max - f.x_min), sy = f.height / (f.y_max - f.y_min);
    const double s = std::min(sx, sy);
    const double w = s * (f.x_max - f.x_min), h = s * (f.y_max - f.y_min);
    f.left += (f.width - w) / 2;
    f.top += (f.height - h) / 2;
    f.width = w;
    f.height = h;
  }
  out << "<g class=\"panel\" id=\"panel" << index << "\">\n";
  out << "<rect x=\"" << num(f.left) << "\" y=\"" << num(f.top) << "\" width=\"" << num(f.width) << "\" height=\""
      << num(f.height) << "\" fill=\"#ffffff\" stroke=\"none\"/>\n";

  // Grid and ticks.
  const auto xt = nice_ticks(f.x_min, f.x_max, std::max(3, static_cast<int>(f.width / 60)));
  const auto yt = nice_ticks(f.y_min, f.y_max, std::max(3, static_cast<int>(f.height / 40)));
  const double x_step = xt.size() > 1 ? xt[1] - xt[0] : 1, y_step = yt.size() > 1 ? yt[1] - yt[0] : 1;
  out << "<g stroke=\"#e0e0e0\" stroke-width=\"1\">\n";
  for (double t : xt)
    out << "<line x1=\"" << num(f.px(t)) << "\" y1=\"" << num(f.top) << "\" x2=\"" << num(f.px(t)) << "\" y2=\""
        << num(f.top + f.height) << "\"/>\n";
  for (double t : yt)
    out << "<line x1=\"" << num(f.left) << "\" y1=\"" << num(f.py(t)) << "\" x2=\"" << num(f.left + f.width)
        << "\" y2=\"" << num(f.py(t)) << "\"/>\n";
  out << "</g>\n";

  // Data layers, clipped here to the plot area (no clipPath: every SVG renderer draws this).
  out << "<g class=\"data\">\n";
  for (const auto& d : panel.densities) {
    if (d.nx < 1 || d.ny < 1 || d.values.size() != static_cast<std::size_t>(d.nx) * static_cast<std::size_t>(d.ny))
      throw std::invalid_argument("plot density '" + d.label + "': " + std::to_string(d.values.size()) +
                                  " values for " + std::to_string(d.nx) + " x " + std::to_string(d.ny));
    double max_value = 0;
    for (double v : d.values) max_value = std::max(max_value, v);
    if (!(max_value > 0)) continue;
    const double cw = (d.x_max - d.x_min) / d.nx, ch = (d.y_max - d.y_min) / d.ny;
    out << "<g stroke=\"none\">\n";
    for (int iy = 0; iy < d.ny; ++iy)
      for (int ix = 0; ix < d.nx; ++ix) {
        const double v = d.values[static_cast<std::size_t>(iy * d.nx + ix)];
        if (!(v > 0)) continue;
        // Square root: the density of a hovering policy spans orders of magnitude.
        const std::string fill = blend_with_white(d.color, 0.05 + 0.8 * std::sqrt(v / max_value));
        // The cell, cut to the plot area.
        const double x_lo = std::max(f.x_min, d.x_min + ix * cw), x_hi = std::min(f.x_max, d.x_min + (ix + 1) * cw);
        const double y_lo = std::max(f.y_min, d.y_min + iy * ch), y_hi = std::min(f.y_max, d.y_min + (iy + 1) * ch);
        if (!(x_hi > x_lo && y_hi > y_lo)) continue;
        out << "<rect x=\"" << num(f.px(x_lo)) << "\" y=\"" << num(f.py(y_hi)) << "\" width=\""
            << num(f.px(x_hi) - f.px(x_lo)) << "\" height=\"" << num(f.py(y_lo) - f.py(y_hi)) << "\" fill=\"" << fill
            << "\"/>\n";
      }
    out << "</g>\n";
  }
  for (const auto& l : panel.lines) {
    for (const auto& run : clipped_runs(f, l.x, l.y)) {
      out << "<polyline fill=\"none\" stroke=\"" << xml_escape(l.color) << "\" stroke-width=\"" << num(l.width_px)
          << "\" stroke-opacity=\"" << num(l.opacity) << "\" stroke-linejoin=\"round\""
          << (l.dashed ? " stroke-dasharray=\"6 4\"" : "") << " points=\"";
      for (std::size_t i = 0; i < run.size(); ++i) out << (i ? " " : "") << num(run[i][0]) << "," << num(run[i][1]);
      out << "\"/>\n";
    }
  }
  for (const auto& e : panel.ellipses) {
    if (!std::isfinite(e.cx + e.cy + e.rx + e.ry + e.angle_rad)) continue;
    const double sx = f.width / (f.x_max - f.x_min), sy = f.height / (f.y_max - f.y_min);
    // SVG rotates clockwise on a y-down screen: a data angle a is -a on screen (equal scales).
    if (!f.inside(e.cx, e.cy)) continue;
    out << "<ellipse cx=\"0\" cy=\"0\" rx=\"" << num(e.rx * sx) << "\" ry=\"" << num(e.ry * sy)
        << "\" transform=\"translate(" << num(f.px(e.cx)) << " " << num(f.py(e.cy)) << ") rotate("
        << num(-e.angle_rad * 180 / std::numbers::pi) << ")\" fill=\"" << xml_escape(e.color)
        << "\" fill-opacity=\"0.08\" stroke=\"" << xml_escape(e.color) << "\" stroke-width=\"" << num(e.width_px)
        << "\"/>\n";
  }
  for (const auto& p : panel.points) {
    const std::size_t n = std::min(p.x.size(), p.y.size());
    for (std::size_t i = 0; i < n; ++i) {
      if (!f.inside(p.x[i], p.y[i])) continue;
      out << "<circle cx=\"" << num(f.px(p.x[i])) << "\" cy=\"" << num(f.py(p.y[i])) << "\" r=\"" << num(p.radius_px)
          << "\" fill=\"" << xml_escape(p.color) << "\" stroke=\"#000000\" stroke-width=\"0.6\"/>\n";
    }
  }
  out << "</g>\n";

  // Axes box, tick labels, axis labels, title.
  out << "<rect x=\"" << num(f.left) << "\" y=\"" << num(f.top) << "\" width=\"" << num(f.width) << "\" height=\""
      << num(f.height) << "\" fill=\"none\" stroke=\"#000000\" stroke-width=\"1\"/>\n";
  out << "<g font-size=\"" << num(kFontPx) << "\" fill=\"#000000\">\n";
  for (double t : xt) {
    out << "<line x1=\"" << num(f.px(t)) << "\" y1=\"" << num(f.top + f.height) << "\" x2=\"" << num(f.px(t))
        << "\" y2=\"" << num(f.top + f.height + 5) << "\" stroke=\"#000000\"/>\n";
    out << "<text x=\"" << num(f.px(t)) << "\" y=\"" << num(f.top + f.height + 18) << "\" text-anchor=\"middle\">"
        << format_tick(t, x_step) << "</text>\n";
  }
  for (double t : yt) {
    out << "<line x1=\"" << num(f.left - 5) << "\" y1=\"" << num(f.py(t)) << "\" x2=\"" << num(f.left) << "\" y2=\""
        << num(f.py(t)) << "\" stroke=\"#000000\"/>\n";
    out << "<text x=\"" << num(f.left - 8) << "\" y=\"" << num(f.py(t) + 4) << "\" text-anchor=\"end\">"
        << format_tick(t, y_step) << "</text>\n";
  }
  out << "<text x=\"" << num(f.left + f.width / 2) << "\" y=\"" << num(f.top + f.height + 36)
      << "\" text-anchor=\"middle\">" << xml_escape(panel.x_label) << "</text>\n";
  const double ylx = x0 + 16, yly = f.top + f.height / 2;
  out << "<text x=\"0\" y=\"0\" text-anchor=\"middle\" transform=\"translate(" << num(ylx) << " " << num(yly)
      << ") rotate(-90)\">" << xml_escape(panel.y_label) << "</text>\n";
  out << "<text x=\"" << num(f.left + f.width / 2) << "\" y=\"" << num(y0 + 18)
      << "\" text-anchor=\"middle\" font-weight=\"bold\">" << xml_escape(panel.title) << "</text>\n";

  // Legend to the right of the plot area.
  const double lx = x0 + width - kMarginRight - legend_width + 12;
  double ly = f.top + 8;
  for (const auto& entry : legend) {
    switch (entry.kind) {
      case LegendEntry::kLine:
        out << "<line x1=\"" << num(lx) << "\" y1=\"" << num(ly) << "\" x2=\"" << num(lx + 22) << "\" y2=\"" << num(ly)
            << "\" stroke=\"" << xml_escape(entry.color) << "\" stroke-width=\"2\""
            << (entry.dashed ? " stroke-dasharray=\"6 4\"" : "") << "/>\n";
        break;
      case LegendEntry::kPoint:
        out << "<circle cx=\"" << num(lx + 11) << "\" cy=\"" << num(ly) << "\" r=\"3.5\" fill=\""
            << xml_escape(entry.color) << "\" stroke=\"#000000\" stroke-width=\"0.6\"/>\n";
        break;
      case LegendEntry::kEllipse:
        out << "<ellipse cx=\"" << num(lx + 11) << "\" cy=\"" << num(ly) << "\" rx=\"10\" ry=\"5\" fill=\"none\" stroke=\""
            << xml_escape(entry.color) << "\" stroke-width=\"1.5\"/>\n";
        break;
      case LegendEntry::kDensity:
        out << "<rect x=\"" << num(lx + 4) << "\" y=\"" << num(ly - 6) << "\" width=\"14\" height=\"12\" fill=\""
            << xml_escape(entry.color) << "\" fill-opacity=\"0.6\"/>\n";
        break;
    }
    out << "<text x=\"" << num(lx + 28) << "\" y=\"" << num(ly + 4) << "\">" << xml_escape(entry.label) << "</text>\n";
    ly += 18;
  }
  out << "</g>\n</g>\n";
}

}  // namespace

std::vector<double> nice_ticks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return ticks;
  const double raw = (hi - lo) / std::max(1, target);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * magnitude >= raw) {
      step = m * magnitude;
      break;
    }
  const double first = std::ceil(lo / step - 1e-9) * step;
  for (double t = first; t <= hi + step * 1e-9; t += step) ticks.push_back(std::abs(t) < step * 1e-9 ? 0.0 : t);
  return ticks;
}

std::string format_tick(double value, double step) {
  int decimals = 0;
  while (decimals < 6 && std::abs(step * std::pow(10.0, decimals) - std::round(step * std::pow(10.0, decimals))) > 1e-6)
    ++decimals;
  char buffer[48];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
  std::string s = buffer;
  if (s == "-0" || s.rfind("-0.", 0) == 0) {
    bool zero = true;
    for (char c : s)
      if (c >= '1' && c <= '9') zero = false;
    if (zero) s.erase(0, 1);
  }
  return s;
}

std::string xml_escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

Ellipse covariance_ellipse(double cx, double cy, double var_x, double cov_xy, double var_y, double scale) {
  // Eigenvalues of the symmetric 2 x 2 covariance and the angle of the major axis.
  const double mean = (var_x + var_y) / 2, diff = (var_x - var_y) / 2;
  const double radius = std::sqrt(diff * diff + cov_xy * cov_xy);
  const double major = std::max(0.0, mean + radius), minor = std::max(0.0, mean - radius);
  Ellipse e;
  e.cx = cx;
  e.cy = cy;
  e.rx = scale * std::sqrt(major);
  e.ry = scale * std::sqrt(minor);
  e.angle_rad = 0.5 * std::atan2(2 * cov_xy, var_x - var_y);
  return e;
}

std::string render_svg(const Figure& figure) {
  const int columns = std::max(1, figure.columns);
  const int rows = std::max(1, (static_cast<int>(figure.panels.size()) + columns - 1) / columns);
  const double title_height = figure.title.empty() ? 0 : kFigureTitleHeight;
  const double width = columns * figure.panel_width_px, height = title_height + rows * figure.panel_height_px;
  std::ostringstream out;
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  out << "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" << num(width) << "\" height=\""
      << num(height) << "\" viewBox=\"0 0 " << num(width) << " " << num(height)
      << "\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\">\n";
  out << "<rect x=\"0\" y=\"0\" width=\"" << num(width) << "\" height=\"" << num(height) << "\" fill=\"#ffffff\"/>\n";
  if (!figure.title.empty())
    out << "<text x=\"" << num(width / 2) << "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\" font-weight=\"bold\">"
        << xml_escape(figure.title) << "</text>\n";
  for (std::size_t i = 0; i < figure.panels.size(); ++i) {
    const int c = static_cast<int>(i) % columns, r = static_cast<int>(i) / columns;
    render_panel(out, figure.panels[i], c * figure.panel_width_px, title_height + r * figure.panel_height_px,
                 figure.panel_width_px, figure.panel_height_px, static_cast<int>(i));
  }
  out << "</svg>\n";
  return out.str();
}

const std::string& palette(std::size_t index) {
  static const std::array<std::string, 10> colors{"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                                  "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#393b79"};
  return colors[index % colors.size()];
}

}  // namespace l2f::evaluator::plot
