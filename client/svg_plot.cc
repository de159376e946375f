#include "client/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <utility>

namespace gtgen::client {
namespace {

constexpr double kRangePadding = 0.04;  // of the data span, each side
constexpr int kTargetTicks = 6;
constexpr double kMarginLeft = 78, kMarginRight = 16, kMarginTop = 34, kMarginBottom = 50;
constexpr double kMarkerRadius = 3.0;
constexpr double kHollowMarkerRadius = 5.0;
constexpr double kLegendRow = 16, kLegendSwatch = 18;
const char* const kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22"};
constexpr int kPaletteSize = sizeof(kPalette) / sizeof(kPalette[0]);

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void Add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  // Padded, and widened if empty or of zero span.
  Range Padded() const {
    Range r = *this;
    if (!(r.hi >= r.lo)) return Range{0.0, 1.0};
    if (r.hi == r.lo) {
      const double w = r.lo == 0.0 ? 1.0 : 0.05 * std::abs(r.lo);
      return Range{r.lo - w, r.hi + w};
    }
    const double pad = kRangePadding * (r.hi - r.lo);
    return Range{r.lo - pad, r.hi + pad};
  }
};

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.2f", v);
  return buf;
}

std::string TickLabel(double v, double step) {
  if (std::abs(v) < 1e-12 * step) v = 0.0;
  char buf[32];
  const double a = std::max(std::abs(v), step);
  if (a >= 1e5 || a < 1e-3) {
    std::snprintf(buf, sizeof(buf), "%.3g", v);
  } else {
    const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
    std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  }
  return buf;
}

// Maps data to pixels inside the plot area.
struct Frame {
  Range x, y;
  double left, right, top, bottom;
  double Px(double v) const { return left + (v - x.lo) / (x.hi - x.lo) * (right - left); }
  double Py(double v) const { return bottom - (v - y.lo) / (y.hi - y.lo) * (bottom - top); }
};

void Axes(const Plot& plot, const Frame& f, std::ostringstream& out) {
  out << "<rect class=\"frame\" x=\"" << Num(f.left) << "\" y=\"" << Num(f.top) << "\" width=\""
      << Num(f.right - f.left) << "\" height=\"" << Num(f.bottom - f.top)
      << "\" fill=\"#fff\" stroke=\"#333\"/>\n";
  const std::vector<double> xt = NiceTicks(f.x.lo, f.x.hi, kTargetTicks);
  const std::vector<double> yt = NiceTicks(f.y.lo, f.y.hi, kTargetTicks);
  const double xstep = xt.size() > 1 ? xt[1] - xt[0] : 1.0;
  const double ystep = yt.size() > 1 ? yt[1] - yt[0] : 1.0;
  out << "<g class=\"ticks\" font-size=\"11\" fill=\"#333\">\n";
  for (double t : xt) {
    const double px = f.Px(t);
    out << "<line x1=\"" << Num(px) << "\" y1=\"" << Num(f.top) << "\" x2=\"" << Num(px)
        << "\" y2=\"" << Num(f.bottom + 4) << "\" stroke=\"#ddd\"/>"
        << "<text x=\"" << Num(px) << "\" y=\"" << Num(f.bottom + 16)
        << "\" text-anchor=\"middle\">" << TickLabel(t, xstep) << "</text>\n";
  }
  for (double t : yt) {
    const double py = f.Py(t);
    out << "<line x1=\"" << Num(f.left - 4) << "\" y1=\"" << Num(py) << "\" x2=\"" << Num(f.right)
        << "\" y2=\"" << Num(py) << "\" stroke=\"#ddd\"/>"
        << "<text x=\"" << Num(f.left - 6) << "\" y=\"" << Num(py + 4)
        << "\" text-anchor=\"end\">" << TickLabel(t, ystep) << "</text>\n";
  }
  out << "</g>\n";
  out << "<text class=\"title\" x=\"" << Num(0.5 * (f.left + f.right))
      << "\" y=\"20\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">"
      << EscapeXml(plot.title) << "</text>\n";
  out << "<text class=\"xlabel\" x=\"" << Num(0.5 * (f.left + f.right)) << "\" y=\""
      << Num(plot.height_px - 10) << "\" text-anchor=\"middle\" font-size=\"12\">"
      << EscapeXml(plot.x_label) << "</text>\n";
  const double ymid = 0.5 * (f.top + f.bottom);
  out << "<text class=\"ylabel\" x=\"14\" y=\"" << Num(ymid)
      << "\" text-anchor=\"middle\" font-size=\"12\" transform=\"rotate(-90 14 " << Num(ymid)
      << ")\">" << EscapeXml(plot.y_label) << "</text>\n";
}

// One polyline per unbroken run of finite points.
void Lines(const PlotSeries& s, const std::string& color, const Frame& f,
           std::ostringstream& out) {
  std::string points;
  auto flush = [&] {
    if (!points.empty()) {
      out << "<polyline class=\"series-line\" fill=\"none\" stroke=\"" << color
          << "\" stroke-width=\"1.6\"" << (s.dashed ? " stroke-dasharray=\"6 4\"" : "")
          << " points=\"" << points << "\"/>\n";
    }
    points.clear();
  };
  for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
    if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) {
      flush();
      continue;
    }
    if (!points.empty()) points += ' ';
    points += Num(f.Px(s.x[i])) + "," + Num(f.Py(s.y[i]));
  }
  flush();
}

void Markers(const PlotSeries& s, const std::string& color, const Frame& f,
             std::ostringstream& out) {
  for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
    if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
    out << "<circle class=\"series-point\" cx=\"" << Num(f.Px(s.x[i])) << "\" cy=\""
        << Num(f.Py(s.y[i])) << "\" r=\"" << (s.hollow ? kHollowMarkerRadius : kMarkerRadius)
        << (s.hollow ? "\" fill=\"none\" stroke=\"" + color + "\" stroke-width=\"1.5\"/>\n"
                     : "\" fill=\"" + color + "\" stroke=\"#000\" stroke-width=\"0.5\"/>\n");
  }
}

void Legend(const Plot& plot, const std::vector<std::string>& colors, const Frame& f,
            std::ostringstream& out) {
  int rows = 0;
  for (const PlotSeries& s : plot.series) rows += s.name.empty() ? 0 : 1;
  if (rows == 0) return;
  size_t longest = 0;
  for (const PlotSeries& s : plot.series) longest = std::max(longest, s.name.size());
  const double w = kLegendSwatch + 12 + 6.2 * static_cast<double>(longest);
  const double h = rows * kLegendRow + 6;
  // The corner whose legend box covers the fewest drawn points.
  double x0 = f.right - w - 6, y0 = f.top + 6;
  int fewest = -1;
  for (const auto& [cx, cy] : {std::pair{f.right - w - 6, f.top + 6}, std::pair{f.left + 6, f.top + 6},
                               std::pair{f.right - w - 6, f.bottom - h - 6},
                               std::pair{f.left + 6, f.bottom - h - 6}}) {
    int covered = 0;
    for (const PlotSeries& s : plot.series) {
      for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        const double px = f.Px(s.x[i]), py = f.Py(s.y[i]);
        covered += px >= cx && px <= cx + w && py >= cy && py <= cy + h;
      }
    }
    if (fewest < 0 || covered < fewest) {
      fewest = covered;
      x0 = cx;
      y0 = cy;
    }
  }
  out << "<g class=\"legend\" font-size=\"11\">\n<rect x=\"" << Num(x0) << "\" y=\"" << Num(y0)
      << "\" width=\"" << Num(w) << "\" height=\"" << Num(h)
      << "\" fill=\"#fff\" fill-opacity=\"0.85\" stroke=\"#999\"/>\n";
  int row = 0;
  for (size_t k = 0; k < plot.series.size(); ++k) {
    const PlotSeries& s = plot.series[k];
    if (s.name.empty()) continue;
    const double y = y0 + 4 + kLegendRow * (row + 0.5);
    const double xs = x0 + 4;
    if (s.style != PlotSeries::Style::kMarkers) {
      out << "<line x1=\"" << Num(xs) << "\" y1=\"" << Num(y) << "\" x2=\""
          << Num(xs + kLegendSwatch) << "\" y2=\"" << Num(y) << "\" stroke=\"" << colors[k]
          << "\" stroke-width=\"2\"" << (s.dashed ? " stroke-dasharray=\"4 3\"" : "") << "/>";
    }
    if (s.style != PlotSeries::Style::kLine) {
      out << "<rect x=\"" << Num(xs + kLegendSwatch / 2 - 3) << "\" y=\"" << Num(y - 3)
          << "\" width=\"6\" height=\"6\" "
          << (s.hollow ? "fill=\"none\" stroke=\"" + colors[k] + "\"" : "fill=\"" + colors[k] + "\"")
          << "/>";
    }
    out << "<text x=\"" << Num(xs + kLegendSwatch + 6) << "\" y=\"" << Num(y + 4) << "\">"
        << EscapeXml(s.name) << "</text>\n";
    ++row;
  }
  out << "</g>\n";
}

}  // namespace

std::string EscapeXml(const std::string& text) {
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

std::vector<double> NiceTicks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi) || target < 1) return ticks;
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10.0 * mag;
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  }
  for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * step; t += step) {
    ticks.push_back(t);
  }
  return ticks;
}

std::string RenderSvg(const Plot& plot) {
  Range xr, yr;
  for (const PlotSeries& s : plot.series) {
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      xr.Add(s.x[i]);
      yr.Add(s.y[i]);
    }
  }
  const Frame f{xr.Padded(), yr.Padded(), kMarginLeft, plot.width_px - kMarginRight, kMarginTop,
                plot.height_px - kMarginBottom};
  std::vector<std::string> colors;
  int next = 0;
  for (const PlotSeries& s : plot.series) {
    colors.push_back(s.color.empty() ? kPalette[next++ % kPaletteSize] : s.color);
  }
  std::ostringstream out;
  out << "<svg class=\"plot\" id=\"" << EscapeXml(plot.id)
      << "\" xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 " << plot.width_px << " "
      << plot.height_px << "\" width=\"100%\" style=\"max-width:" << plot.width_px
      << "px\" font-family=\"sans-serif\" role=\"img\" aria-label=\"" << EscapeXml(plot.title)
      << "\">\n";
  Axes(plot, f, out);
  out << "<g class=\"data\">\n";
  for (size_t k = 0; k < plot.series.size(); ++k) {
    const PlotSeries& s = plot.series[k];
    if (s.style != PlotSeries::Style::kMarkers) Lines(s, colors[k], f, out);
    if (s.style != PlotSeries::Style::kLine) Markers(s, colors[k], f, out);
  }
  out << "</g>\n";
  Legend(plot, colors, f, out);
  out << "</svg>\n";
  return out.str();
}

}  // namespace gtgen::client
