// A small SVG plotting module for the HTML report (gtgen report): x-y plots
// with linear axes, "nice" ticks (1, 2, 5 x 10^k), axis labels with units,
// a legend, lines and point markers. No C++ plotting library in Debian fits a
// self-contained page (issue 17), so the report writes its SVG with this.
//
// The SVG is inline-ready (no external references, no scripts) and scales
// with the page (viewBox, width 100%). Each plot is an <svg class="plot">
// with its data inside <g class="data">: a series drawn as a line is one
// <polyline> whose `points` holds one "x,y" pair per drawn value; markers are
// one <circle> each. Non-finite values are left out (a line is broken there).
// Thread-safe: pure functions.
#ifndef GTGEN_CLIENT_SVG_PLOT_H_
#define GTGEN_CLIENT_SVG_PLOT_H_

#include <string>
#include <utility>
#include <vector>

namespace gtgen::client {

struct PlotSeries {
  enum class Style { kLine, kMarkers, kLineAndMarkers };
  PlotSeries() = default;
  PlotSeries(std::string name_, std::vector<double> x_, std::vector<double> y_,
             Style style_ = Style::kLine, std::string color_ = "", bool dashed_ = false)
      : name(std::move(name_)), x(std::move(x_)), y(std::move(y_)), style(style_),
        color(std::move(color_)), dashed(dashed_) {}
  std::string name;  // the legend's text; empty: not in the legend
  std::vector<double> x, y;
  Style style = Style::kLine;
  std::string color;  // CSS colour; empty: the next of the palette
  bool dashed = false;
  bool hollow = false;  // markers as larger open circles (visible around another series' dots)
};

struct Plot {
  Plot(std::string id_, std::string title_, std::string x_label_, std::string y_label_)
      : id(std::move(id_)), title(std::move(title_)), x_label(std::move(x_label_)),
        y_label(std::move(y_label_)) {}
  std::string id;       // the svg's id (letters, digits, '-')
  std::string title;
  std::string x_label;  // with the unit, e.g. "energy E [ft]"
  std::string y_label;
  std::vector<PlotSeries> series;
  int width_px = 640;
  int height_px = 400;
};

// The <svg> element of `plot`. Axis ranges cover every finite value of every
// series (padded by kRangePadding of the span; a zero span is widened). The
// legend goes in the corner of the plot area with the fewest drawn points.
std::string RenderSvg(const Plot& plot);

// Text escaped for HTML / SVG content and attributes (& < > ").
std::string EscapeXml(const std::string& text);

// Tick positions covering [lo, hi] with about `target` steps of 1, 2 or 5 x 10^k.
std::vector<double> NiceTicks(double lo, double hi, int target);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_SVG_PLOT_H_
