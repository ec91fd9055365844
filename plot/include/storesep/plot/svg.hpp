#pragma once
// SVG figures of trajectory records (issue 8, `storesep plot`; docs/plot.md):
// the reports' trajectory figures (Vol. II Figs. 16-19, Vol. I Fig. 28): cg
// displacement x, y, z and attitude psi, theta, phi against time, one panel
// each, several records overlaid, each record's segments told apart by their
// per-point source (captive "rig" solid, "extension" dashed) and an
// extension's uncertainty band (/band) shaded. Plain SVG 1.1 text; no
// dependency beyond the record reader.
#include <string>
#include <vector>

#include "storesep/core/record.hpp"
#include "storesep/sweep/result_file.hpp"

namespace storesep::plot {

/// A polyline in data coordinates.
struct Series {
  std::vector<double> x, y;
  std::string colour = "#1f77b4";
  bool dashed = false;
  double width = 1.6;
};

/// A shaded band between lo(x) and hi(x).
struct Band {
  std::vector<double> x, lo, hi;
  std::string colour = "#1f77b4";
  double opacity = 0.2;
};

/// An interval of the x axis shaded over the panel's whole height (the time
/// an extension flies beyond its model grid's data).
struct Span {
  double x0 = 0.0, x1 = 0.0;
  std::string colour = "#888888";
  double opacity = 0.15;
};

/// Markers (an envelope plot's cases).
struct Markers {
  std::vector<double> x, y;
  std::string colour = "#2ca02c";
  char shape = 'o';  ///< 'o' circle, 'x' cross
};

/// One panel: axes with ticks and labels around its series.
struct Panel {
  std::string title, x_label, y_label;
  std::vector<Span> spans;  ///< drawn first
  std::vector<Band> bands;
  std::vector<Series> series;
  std::vector<Markers> markers;
};

struct LegendEntry {
  std::string label;
  std::string colour;
  bool dashed = false;
  bool filled = false;  ///< a band swatch
  char marker = 0;      ///< a marker swatch
};

/// Panels laid out in `columns` columns, a title and a legend underneath.
struct Figure {
  std::string title;
  int columns = 3;
  double panel_width = 360.0, panel_height = 240.0;  ///< px
  std::vector<Panel> panels;
  std::vector<LegendEntry> legend;
};

/// The SVG document of `figure`.
std::string RenderSvg(const Figure& figure);

/// "Nice" tick positions covering [lo, hi] (about `target` of them, steps of
/// 1, 2 or 5 times a power of ten).
std::vector<double> NiceTicks(double lo, double hi, int target = 5);

/// A record to draw and the name its legend shows.
struct LabelledRecord {
  std::string label;
  core::TrajectoryRecord record;
};

/// The trajectory figure of the records: six panels (x, y, z in ft; psi,
/// theta, phi in deg, flight axes, against t in s). Within a record, points
/// whose source is "extension" are drawn dashed, others solid, and the point
/// where the source changes is in both parts so that the line is unbroken.
/// A record with a /band table gets its 95 % band shaded.
Figure TrajectoryFigure(const std::vector<LabelledRecord>& records, std::string title = "");

/// The release-envelope figure of a sweep result (docs/sweep.md): one panel
/// over the study's two envelope parameters, each case a marker, safe green
/// circles, unsafe red crosses. Throws std::invalid_argument if an envelope
/// key is not one of the study's parameters.
Figure EnvelopeFigure(const sweep::SweepTable& table, std::string title = "");

}  // namespace storesep::plot
