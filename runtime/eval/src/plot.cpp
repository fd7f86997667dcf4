// Cairo plots: one drawing function, rendered on an SVG and on an image (PNG) surface.
#include "furrow/eval/plot.hpp"

#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>

#include "furrow/common/error.hpp"

namespace furrow::eval {

Plane parsePlane(const std::string& s) {
  if (s == "auto") return Plane::kAuto;
  if (s == "xy") return Plane::kXY;
  if (s == "xz") return Plane::kXZ;
  if (s == "yz") return Plane::kYZ;
  throw InvalidInput("unknown plot plane '" + s + "' (auto, xy, xz, yz)");
}

Series toSeries(const Trajectory& t, const std::string& label) {
  Series s{label, {}};
  s.points.reserve(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) s.points.push_back(t.position(i));
  return s;
}

namespace {

struct Rgb {
  double r, g, b;
};
// Colour-blind-friendly palette (Okabe & Ito, 2008) for the estimates.
constexpr std::array<Rgb, 7> kPalette{{{0.000, 0.447, 0.698},
                                       {0.835, 0.369, 0.000},
                                       {0.000, 0.620, 0.451},
                                       {0.800, 0.475, 0.655},
                                       {0.902, 0.624, 0.000},
                                       {0.337, 0.706, 0.914},
                                       {0.941, 0.894, 0.259}}};
constexpr Rgb kInk{0.15, 0.15, 0.17};
constexpr Rgb kGrid{0.88, 0.89, 0.91};
constexpr Rgb kRef{0.25, 0.25, 0.25};
const char* const kFont = "DejaVu Sans";

void setColor(cairo_t* cr, const Rgb& c, double a = 1.0) { cairo_set_source_rgba(cr, c.r, c.g, c.b, a); }

/// A "nice" tick step (1, 2, 5 × 10^k) giving about `target` intervals over `range`.
double niceStep(double range, int target) {
  if (!(range > 0.0)) return 1.0;
  const double raw = range / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f < 1.5 ? 1.0 : f < 3.5 ? 2.0 : f < 7.5 ? 5.0 : 10.0) * mag;
}

std::string tickLabel(double v, double step) {
  const int dec = std::max(0, int(-std::floor(std::log10(step) + 1e-9)));
  char buf[64];
  if (std::abs(v) < step * 1e-6) v = 0.0;
  std::snprintf(buf, sizeof buf, "%.*f", dec, v);
  return buf;
}

enum class Align { kLeft, kCenter, kRight };
void text(cairo_t* cr, const std::string& s, double x, double y, double size, Align a, bool bold = false,
          bool vertical = false) {
  cairo_select_font_face(cr, kFont, CAIRO_FONT_SLANT_NORMAL, bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  const double dx = a == Align::kLeft ? 0.0 : a == Align::kCenter ? -e.width / 2 - e.x_bearing : -e.width - e.x_bearing;
  cairo_save(cr);
  cairo_translate(cr, x, y);
  if (vertical) cairo_rotate(cr, -M_PI / 2);
  cairo_move_to(cr, dx, 0.0);
  cairo_show_text(cr, s.c_str());
  cairo_restore(cr);
}

double textWidth(cairo_t* cr, const std::string& s, double size) {
  cairo_select_font_face(cr, kFont, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  return e.x_advance;
}

/// Data → device mapping of a rectangular plot area.
struct Axes {
  double x0, y0, w, h;          // plot area in device units (y0 = top)
  double xmin, xmax, ymin, ymax;
  double px(double x) const { return x0 + (x - xmin) / (xmax - xmin) * w; }
  double py(double y) const { return y0 + h - (y - ymin) / (ymax - ymin) * h; }
};

/// Tick values k·step within [lo, hi] (at most 200; none if the range cannot be resolved).
std::vector<double> ticks(double lo, double hi, double step) {
  std::vector<double> out;
  const double k0 = std::ceil(lo / step), k1 = std::floor(hi / step + 1e-9);
  if (!std::isfinite(k0) || !std::isfinite(k1) || k1 - k0 > 200) return out;
  for (double k = k0; k <= k1; k += 1.0) out.push_back(k * step);
  return out;
}

void drawFrameAndGrid(cairo_t* cr, const Axes& ax, const std::string& xlabel, const std::string& ylabel) {
  const double sx = niceStep(ax.xmax - ax.xmin, std::max(3, int(ax.w / 90)));
  const double sy = niceStep(ax.ymax - ax.ymin, std::max(3, int(ax.h / 70)));
  const std::vector<double> tx = ticks(ax.xmin, ax.xmax, sx), ty = ticks(ax.ymin, ax.ymax, sy);
  // background of the plot area
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_rectangle(cr, ax.x0, ax.y0, ax.w, ax.h);
  cairo_fill(cr);
  cairo_set_line_width(cr, 1.0);
  setColor(cr, kGrid);
  for (double x : tx) {
    cairo_move_to(cr, std::round(ax.px(x)) + 0.5, ax.y0);
    cairo_line_to(cr, std::round(ax.px(x)) + 0.5, ax.y0 + ax.h);
  }
  for (double y : ty) {
    cairo_move_to(cr, ax.x0, std::round(ax.py(y)) + 0.5);
    cairo_line_to(cr, ax.x0 + ax.w, std::round(ax.py(y)) + 0.5);
  }
  cairo_stroke(cr);
  setColor(cr, kInk);
  for (double x : tx) text(cr, tickLabel(x, sx), ax.px(x), ax.y0 + ax.h + 18, 12, Align::kCenter);
  for (double y : ty) text(cr, tickLabel(y, sy), ax.x0 - 8, ax.py(y) + 4, 12, Align::kRight);
  cairo_set_line_width(cr, 1.2);
  setColor(cr, kInk, 0.8);
  cairo_rectangle(cr, ax.x0, ax.y0, ax.w, ax.h);
  cairo_stroke(cr);
  text(cr, xlabel, ax.x0 + ax.w / 2, ax.y0 + ax.h + 42, 14, Align::kCenter);
  text(cr, ylabel, ax.x0 - 58, ax.y0 + ax.h / 2, 14, Align::kCenter, false, true);
}

struct LegendEntry {
  std::string label;
  Rgb color;
  double width;
  bool dashed;
  bool band = false;
};

/// Legend box in the corner of the plot area that covers the fewest of `data` (data units;
/// ties → top right, then top left, bottom right, bottom left).
void drawLegend(cairo_t* cr, const Axes& ax, const std::vector<LegendEntry>& entries,
                const std::vector<Eigen::Vector2d>& data = {}) {
  if (entries.empty()) return;
  double wmax = 0;
  for (const auto& e : entries) wmax = std::max(wmax, textWidth(cr, e.label, 13));
  const double row = 20, pad = 10, sample = 28;
  const double bw = pad * 3 + sample + wmax, bh = pad * 2 + row * double(entries.size()) - 4;
  const std::array<std::pair<double, double>, 4> corners{{{ax.x0 + ax.w - bw - 10, ax.y0 + 10},
                                                          {ax.x0 + 10, ax.y0 + 10},
                                                          {ax.x0 + ax.w - bw - 10, ax.y0 + ax.h - bh - 10},
                                                          {ax.x0 + 10, ax.y0 + ax.h - bh - 10}}};
  std::size_t best = 0, best_count = std::numeric_limits<std::size_t>::max();
  for (std::size_t c = 0; c < corners.size(); ++c) {
    std::size_t count = 0;
    for (const auto& p : data) {
      const double x = ax.px(p.x()), y = ax.py(p.y());
      if (x >= corners[c].first - 4 && x <= corners[c].first + bw + 4 && y >= corners[c].second - 4 &&
          y <= corners[c].second + bh + 4)
        ++count;
    }
    if (count < best_count) best = c, best_count = count;
  }
  const double bx = corners[best].first, by = corners[best].second;
  cairo_set_source_rgba(cr, 1, 1, 1, 0.9);
  cairo_rectangle(cr, bx, by, bw, bh);
  cairo_fill_preserve(cr);
  setColor(cr, kInk, 0.35);
  cairo_set_line_width(cr, 0.8);
  cairo_stroke(cr);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const auto& e = entries[i];
    const double y = by + pad + row * double(i) + 7;
    if (e.band) {
      setColor(cr, e.color, 0.18);
      cairo_rectangle(cr, bx + pad, y - 6, sample, 12);
      cairo_fill(cr);
    } else {
      setColor(cr, e.color);
      cairo_set_line_width(cr, e.width);
      if (e.dashed) {
        const double d[] = {6.0, 4.0};
        cairo_set_dash(cr, d, 2, 0);
      }
      cairo_move_to(cr, bx + pad, y);
      cairo_line_to(cr, bx + pad + sample, y);
      cairo_stroke(cr);
      cairo_set_dash(cr, nullptr, 0, 0);
    }
    setColor(cr, kInk);
    text(cr, e.label, bx + 2 * pad + sample, y + 4.5, 13, Align::kLeft);
  }
}

void polyline(cairo_t* cr, const Axes& ax, const std::vector<Eigen::Vector2d>& p) {
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (i == 0)
      cairo_move_to(cr, ax.px(p[i].x()), ax.py(p[i].y()));
    else
      cairo_line_to(cr, ax.px(p[i].x()), ax.py(p[i].y()));
  }
}

/// Render `draw(cr)` on a width×height canvas to `<prefix>.svg` and `<prefix>.png`.
std::vector<std::string> renderBoth(const std::string& prefix, const PlotStyle& st,
                                    const std::function<void(cairo_t*)>& draw) {
  const std::string svg = prefix + ".svg", png = prefix + ".png";
  {
    cairo_surface_t* s = cairo_svg_surface_create(svg.c_str(), st.width_px, st.height_px);
    if (cairo_surface_status(s) != CAIRO_STATUS_SUCCESS) {
      cairo_surface_destroy(s);
      throw Error(svg + ": cannot create SVG surface");
    }
    cairo_t* cr = cairo_create(s);
    draw(cr);
    cairo_destroy(cr);
    cairo_surface_finish(s);
    const cairo_status_t status = cairo_surface_status(s);
    cairo_surface_destroy(s);
    if (status != CAIRO_STATUS_SUCCESS) throw Error(svg + ": " + cairo_status_to_string(status));
  }
  {
    const int w = int(std::lround(st.width_px * st.png_scale)), h = int(std::lround(st.height_px * st.png_scale));
    cairo_surface_t* s = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, w, h);
    cairo_t* cr = cairo_create(s);
    cairo_scale(cr, st.png_scale, st.png_scale);
    draw(cr);
    cairo_destroy(cr);
    const cairo_status_t status = cairo_surface_write_to_png(s, png.c_str());
    cairo_surface_destroy(s);
    if (status != CAIRO_STATUS_SUCCESS) throw Error(png + ": " + cairo_status_to_string(status));
  }
  return {svg, png};
}

void background(cairo_t* cr, const PlotStyle& st) {
  cairo_set_source_rgb(cr, 0.975, 0.977, 0.98);
  cairo_paint(cr);
  if (!st.title.empty()) {
    setColor(cr, kInk);
    text(cr, st.title, st.width_px / 2.0, 30, 17, Align::kCenter, true);
  }
}

}  // namespace

std::vector<std::string> plotTopView(const Series& reference, const std::vector<Series>& estimates, Plane plane,
                                     const PlotStyle& st, const std::string& prefix) {
  std::size_t total = reference.points.size();
  for (const auto& e : estimates) total += e.points.size();
  if (total == 0) throw InvalidInput("top-view plot: nothing to draw");
  // Choose the plane: drop the axis of least spread of the reference (or of all points).
  int a = 0, b = 1;
  if (plane == Plane::kAuto) {
    const Series& base = reference.points.empty() ? estimates.front() : reference;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (const auto& p : base.points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    Eigen::Index drop = 2;
    (hi - lo).minCoeff(&drop);
    a = drop == 0 ? 1 : 0;
    b = drop == 2 ? 1 : 2;
  } else if (plane == Plane::kXZ) {
    b = 2;
  } else if (plane == Plane::kYZ) {
    a = 1;
    b = 2;
  }
  auto project = [&](const Series& s) {
    std::vector<Eigen::Vector2d> out;
    out.reserve(s.points.size());
    for (const auto& p : s.points)
      if (p.allFinite()) out.emplace_back(p[a], p[b]);
    return out;
  };
  const std::vector<Eigen::Vector2d> ref2 = project(reference);
  std::vector<std::vector<Eigen::Vector2d>> est2;
  for (const auto& e : estimates) est2.push_back(project(e));
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  auto grow = [&](const std::vector<Eigen::Vector2d>& v) {
    for (const auto& p : v) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  };
  grow(ref2);
  for (const auto& e : est2) grow(e);
  if (!lo.allFinite()) throw InvalidInput("top-view plot: no finite positions");

  const double left = 84, right = 28, top = st.title.empty() ? 24 : 52, bottom = 64;
  Axes ax{left, top, st.width_px - left - right, st.height_px - top - bottom, 0, 0, 0, 0};
  // Equal aspect: metres per device unit the same on both axes, data centred, 4 % margin.
  Eigen::Vector2d span = (hi - lo).cwiseMax(1e-3) * 1.08;
  const double mpu = std::max(span.x() / ax.w, span.y() / ax.h);
  const Eigen::Vector2d c = 0.5 * (lo + hi);
  ax.xmin = c.x() - 0.5 * mpu * ax.w;
  ax.xmax = c.x() + 0.5 * mpu * ax.w;
  ax.ymin = c.y() - 0.5 * mpu * ax.h;
  ax.ymax = c.y() + 0.5 * mpu * ax.h;
  const char* names = "xyz";
  const std::string xl = std::string(1, names[a]) + " [m]", yl = std::string(1, names[b]) + " [m]";

  return renderBoth(prefix, st, [&](cairo_t* cr) {
    background(cr, st);
    drawFrameAndGrid(cr, ax, xl, yl);
    cairo_save(cr);
    cairo_rectangle(cr, ax.x0, ax.y0, ax.w, ax.h);
    cairo_clip(cr);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
    std::vector<LegendEntry> legend;
    if (!ref2.empty()) {
      setColor(cr, kRef);
      cairo_set_line_width(cr, 1.6);
      const double d[] = {6.0, 4.0};
      cairo_set_dash(cr, d, 2, 0);
      polyline(cr, ax, ref2);
      cairo_stroke(cr);
      cairo_set_dash(cr, nullptr, 0, 0);
      legend.push_back({reference.label.empty() ? "reference" : reference.label, kRef, 1.6, true});
    }
    for (std::size_t k = 0; k < est2.size(); ++k) {
      const Rgb col = kPalette[k % kPalette.size()];
      setColor(cr, col, 0.95);
      cairo_set_line_width(cr, 1.8);
      polyline(cr, ax, est2[k]);
      cairo_stroke(cr);
      legend.push_back({estimates[k].label.empty() ? "estimate " + std::to_string(k + 1) : estimates[k].label, col,
                        1.8, false});
    }
    // Start (circle) and end (square) marks of every drawn series.
    auto marks = [&](const std::vector<Eigen::Vector2d>& p, const Rgb& col) {
      if (p.empty()) return;
      setColor(cr, col);
      cairo_arc(cr, ax.px(p.front().x()), ax.py(p.front().y()), 4.5, 0, 2 * M_PI);
      cairo_fill(cr);
      cairo_rectangle(cr, ax.px(p.back().x()) - 4, ax.py(p.back().y()) - 4, 8, 8);
      cairo_set_line_width(cr, 1.6);
      cairo_stroke(cr);
    };
    marks(ref2, kRef);
    for (std::size_t k = 0; k < est2.size(); ++k) marks(est2[k], kPalette[k % kPalette.size()]);
    cairo_restore(cr);
    std::vector<Eigen::Vector2d> all = ref2;
    for (const auto& e : est2) all.insert(all.end(), e.begin(), e.end());
    drawLegend(cr, ax, legend, all);
    setColor(cr, kInk, 0.6);
    text(cr, "\u25CF start   \u25A1 end", ax.x0 + 4, ax.y0 + ax.h + 56, 11, Align::kLeft);
  });
}

std::vector<std::string> plotErrorOverTime(const std::vector<double>& t_s, const std::vector<double>& error,
                                           const ErrorStats& stats, const std::string& unit, const PlotStyle& st,
                                           const std::string& prefix, const std::string& x_label) {
  if (t_s.size() != error.size() || t_s.empty()) throw InvalidInput("error plot: need equal, non-empty t and error");
  const double t0 = t_s.front();
  double tmax = 0, emax = 0;
  for (std::size_t i = 0; i < t_s.size(); ++i) {
    tmax = std::max(tmax, t_s[i] - t0);
    if (std::isfinite(error[i])) emax = std::max(emax, error[i]);
  }
  const double left = 84, right = 28, top = st.title.empty() ? 24 : 52, bottom = 64;
  Axes ax{left, top, st.width_px - left - right, st.height_px - top - bottom, 0, std::max(tmax, 1e-6), 0,
          std::max(emax, 1e-9) * 1.12};
  return renderBoth(prefix, st, [&](cairo_t* cr) {
    background(cr, st);
    drawFrameAndGrid(cr, ax, x_label, "error [" + unit + "]");
    cairo_save(cr);
    cairo_rectangle(cr, ax.x0, ax.y0, ax.w, ax.h);
    cairo_clip(cr);
    const Rgb band{0.0, 0.447, 0.698};
    setColor(cr, band, 0.12);
    const double lo = std::max(0.0, stats.mean - stats.std), hi = stats.mean + stats.std;
    cairo_rectangle(cr, ax.x0, ax.py(hi), ax.w, ax.py(lo) - ax.py(hi));
    cairo_fill(cr);
    setColor(cr, kPalette[0]);
    cairo_set_line_width(cr, 1.3);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    bool pen = false;
    for (std::size_t i = 0; i < t_s.size(); ++i) {
      if (!std::isfinite(error[i])) {
        pen = false;
        continue;
      }
      const double x = ax.px(t_s[i] - t0), y = ax.py(error[i]);
      if (pen)
        cairo_line_to(cr, x, y);
      else
        cairo_move_to(cr, x, y);
      pen = true;
    }
    cairo_stroke(cr);
    const std::array<std::pair<double, Rgb>, 3> lines{
        {{stats.rmse, {0.835, 0.369, 0.0}}, {stats.mean, {0.0, 0.62, 0.451}}, {stats.median, {0.8, 0.475, 0.655}}}};
    const double d[] = {7.0, 4.0};
    cairo_set_dash(cr, d, 2, 0);
    cairo_set_line_width(cr, 1.6);
    for (const auto& [v, c] : lines) {
      setColor(cr, c);
      cairo_move_to(cr, ax.x0, ax.py(v));
      cairo_line_to(cr, ax.x0 + ax.w, ax.py(v));
      cairo_stroke(cr);
    }
    cairo_set_dash(cr, nullptr, 0, 0);
    cairo_restore(cr);
    char buf[4][96];
    std::snprintf(buf[0], sizeof buf[0], "error [%s]", unit.c_str());
    std::snprintf(buf[1], sizeof buf[1], "rmse %.4g", stats.rmse);
    std::snprintf(buf[2], sizeof buf[2], "mean %.4g (band: \u00B1 std %.3g)", stats.mean, stats.std);
    std::snprintf(buf[3], sizeof buf[3], "median %.4g", stats.median);
    std::vector<Eigen::Vector2d> pts;
    for (std::size_t i = 0; i < t_s.size(); ++i)
      if (std::isfinite(error[i])) pts.emplace_back(t_s[i] - t0, error[i]);
    drawLegend(cr, ax,
               {{buf[0], kPalette[0], 1.3, false},
                {buf[1], lines[0].second, 1.6, true},
                {buf[2], lines[1].second, 1.6, true},
                {buf[3], lines[2].second, 1.6, true}},
               pts);
  });
}

}  // namespace furrow::eval
