// SVG figures (svg.hpp).
#include "storesep/plot/svg.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

namespace storesep::plot {

namespace {

// Panel margins (px): room for tick labels left and below, the title above.
constexpr double kLeft = 62.0, kRight = 14.0, kTop = 26.0, kBottom = 40.0;
constexpr double kTitleHeight = 34.0, kLegendRow = 20.0;

const std::array<const char*, 8> kPalette = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                                             "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};

std::string Escape(const std::string& text) {
  std::string out;
  for (const char c : text) {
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

std::string TickLabel(double v, double step) {
  if (std::abs(v) < 1e-12 * std::max(1.0, step)) v = 0.0;
  const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  return fmt::format("{:.{}f}", v, std::min(decimals, 6));
}

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void Add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  void Widen() {
    if (!std::isfinite(lo)) {
      lo = 0.0;
      hi = 1.0;
    }
    if (hi - lo < 1e-9 * std::max(1.0, std::abs(hi))) {
      const double pad = std::max(1e-3, 0.05 * std::abs(hi));
      lo -= pad;
      hi += pad;
    }
  }
};

/// Maps data to pixels inside one panel's plot area.
struct Mapping {
  double x0, y0, w, h;  // plot area, px
  double xlo, xhi, ylo, yhi;
  double X(double x) const { return x0 + (x - xlo) / (xhi - xlo) * w; }
  double Y(double y) const { return y0 + h - (y - ylo) / (yhi - ylo) * h; }
};

void RenderPanel(const Panel& panel, double ox, double oy, double width, double height,
                 std::string& svg) {
  Range xr, yr;
  for (const Series& s : panel.series) {
    for (const double v : s.x) xr.Add(v);
    for (const double v : s.y) yr.Add(v);
  }
  for (const Band& b : panel.bands) {
    for (const double v : b.x) xr.Add(v);
    for (const double v : b.lo) yr.Add(v);
    for (const double v : b.hi) yr.Add(v);
  }
  for (const Markers& m : panel.markers) {
    for (const double v : m.x) xr.Add(v);
    for (const double v : m.y) yr.Add(v);
  }
  xr.Widen();
  yr.Widen();
  if (!panel.markers.empty()) {  // markers whole inside the frame
    const double px = 0.05 * (xr.hi - xr.lo), py = 0.05 * (yr.hi - yr.lo);
    xr.lo -= px;
    xr.hi += px;
    yr.lo -= py;
    yr.hi += py;
  }
  const std::vector<double> xt = NiceTicks(xr.lo, xr.hi);
  const std::vector<double> yt = NiceTicks(yr.lo, yr.hi);
  // Axes span the ticks so that the frame ends on a labelled value.
  Mapping m{ox + kLeft, oy + kTop, width - kLeft - kRight, height - kTop - kBottom,
            std::min(xr.lo, xt.front()), std::max(xr.hi, xt.back()),
            std::min(yr.lo, yt.front()), std::max(yr.hi, yt.back())};
  const std::string clip = fmt::format("clip{:.0f}_{:.0f}", ox, oy);
  svg += fmt::format(
      "<clipPath id=\"{}\"><rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\"/>"
      "</clipPath>\n",
      clip, m.x0, m.y0, m.w, m.h);
  svg += fmt::format(
      "<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"white\" "
      "stroke=\"#444\" stroke-width=\"1\"/>\n",
      m.x0, m.y0, m.w, m.h);
  const double xstep = xt.size() > 1 ? xt[1] - xt[0] : 1.0;
  const double ystep = yt.size() > 1 ? yt[1] - yt[0] : 1.0;
  for (const double v : xt) {
    const double px = m.X(v);
    svg += fmt::format(
        "<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" stroke=\"#ddd\"/>\n"
        "<text x=\"{0:.1f}\" y=\"{3:.1f}\" text-anchor=\"middle\">{4}</text>\n",
        px, m.y0, m.y0 + m.h, m.y0 + m.h + 14.0, TickLabel(v, xstep));
  }
  for (const double v : yt) {
    const double py = m.Y(v);
    svg += fmt::format(
        "<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{2:.1f}\" y2=\"{1:.1f}\" stroke=\"#ddd\"/>\n"
        "<text x=\"{3:.1f}\" y=\"{4:.1f}\" text-anchor=\"end\">{5}</text>\n",
        m.x0, py, m.x0 + m.w, m.x0 - 5.0, py + 4.0, TickLabel(v, ystep));
  }
  svg += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\" "
                     "font-weight=\"bold\">{}</text>\n",
                     m.x0 + m.w / 2, oy + 17.0, Escape(panel.title));
  svg += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\">{}</text>\n",
                     m.x0 + m.w / 2, m.y0 + m.h + 31.0, Escape(panel.x_label));
  svg += fmt::format("<text transform=\"translate({:.1f},{:.1f}) rotate(-90)\" "
                     "text-anchor=\"middle\">{}</text>\n",
                     ox + 13.0, m.y0 + m.h / 2, Escape(panel.y_label));

  svg += fmt::format("<g clip-path=\"url(#{})\">\n", clip);
  for (const Span& s : panel.spans) {
    svg += fmt::format(
        "<rect x=\"{:.2f}\" y=\"{:.1f}\" width=\"{:.2f}\" height=\"{:.1f}\" fill=\"{}\" "
        "fill-opacity=\"{}\" stroke=\"none\"/>\n",
        m.X(s.x0), m.y0, m.X(s.x1) - m.X(s.x0), m.h, s.colour, s.opacity);
  }
  for (const Band& b : panel.bands) {
    if (b.x.empty()) continue;
    std::string points;
    for (std::size_t i = 0; i < b.x.size(); ++i) {
      points += fmt::format("{:.2f},{:.2f} ", m.X(b.x[i]), m.Y(b.hi[i]));
    }
    for (std::size_t i = b.x.size(); i-- > 0;) {
      points += fmt::format("{:.2f},{:.2f} ", m.X(b.x[i]), m.Y(b.lo[i]));
    }
    svg += fmt::format("<polygon points=\"{}\" fill=\"{}\" fill-opacity=\"{}\" stroke=\"none\"/>\n",
                       points, b.colour, b.opacity);
  }
  for (const Series& s : panel.series) {
    if (s.x.size() < 2) continue;
    std::string points;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      points += fmt::format("{:.2f},{:.2f} ", m.X(s.x[i]), m.Y(s.y[i]));
    }
    svg += fmt::format(
        "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\"{}/>\n", points,
        s.colour, s.width, s.dashed ? " stroke-dasharray=\"6,4\"" : "");
  }
  for (const Markers& mk : panel.markers) {
    for (std::size_t i = 0; i < mk.x.size(); ++i) {
      const double px = m.X(mk.x[i]), py = m.Y(mk.y[i]);
      if (mk.shape == 'x') {
        svg += fmt::format(
            "<path d=\"M{0:.1f},{1:.1f} l6,6 m0,-6 l-6,6\" stroke=\"{2}\" stroke-width=\"1.5\"/>\n",
            px - 3.0, py - 3.0, mk.colour);
      } else {
        svg += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"3\" fill=\"{}\"/>\n", px, py,
                           mk.colour);
      }
    }
  }
  svg += "</g>\n";
}

}  // namespace

std::vector<double> NiceTicks(double lo, double hi, int target) {
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (const double f : {1.0, 2.0, 5.0, 10.0}) {
    step = f * mag;
    if (step >= raw) break;
  }
  std::vector<double> ticks;
  for (double v = std::floor(lo / step) * step; v <= hi + 0.5 * step; v += step) {
    ticks.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
    if (v >= hi) break;
  }
  return ticks;
}

std::string RenderSvg(const Figure& figure) {
  const int columns = std::max(1, figure.columns);
  const int rows = static_cast<int>((figure.panels.size() + columns - 1) / columns);
  const int legend_rows =
      static_cast<int>((figure.legend.size() + 2) / 3);  // three entries a row
  const double width = columns * figure.panel_width;
  const double height = kTitleHeight + rows * figure.panel_height + legend_rows * kLegendRow + 12.0;
  std::string svg = fmt::format(
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{0:.0f}\" "
      "height=\"{1:.0f}\" viewBox=\"0 0 {0:.0f} {1:.0f}\" font-family=\"sans-serif\" "
      "font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
      width, height);
  svg += fmt::format("<text x=\"{:.1f}\" y=\"22\" text-anchor=\"middle\" font-size=\"15\" "
                     "font-weight=\"bold\">{}</text>\n",
                     width / 2, Escape(figure.title));
  for (std::size_t i = 0; i < figure.panels.size(); ++i) {
    const double ox = static_cast<double>(i % columns) * figure.panel_width;
    const double oy = kTitleHeight + static_cast<double>(i / columns) * figure.panel_height;
    RenderPanel(figure.panels[i], ox, oy, figure.panel_width, figure.panel_height, svg);
  }
  const double ly = kTitleHeight + rows * figure.panel_height + 4.0;
  const double entry_width = width / 3.0;
  for (std::size_t i = 0; i < figure.legend.size(); ++i) {
    const LegendEntry& e = figure.legend[i];
    const double x = 20.0 + static_cast<double>(i % 3) * entry_width;
    const double y = ly + static_cast<double>(i / 3) * kLegendRow + 10.0;
    if (e.filled) {
      svg += fmt::format("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"28\" height=\"10\" fill=\"{}\" "
                         "fill-opacity=\"0.25\"/>\n",
                         x, y - 5.0, e.colour);
    } else if (e.marker == 'x') {
      svg += fmt::format(
          "<path d=\"M{0:.1f},{1:.1f} l6,6 m0,-6 l-6,6\" stroke=\"{2}\" stroke-width=\"1.5\"/>\n",
          x + 11.0, y - 3.0, e.colour);
    } else if (e.marker != 0) {
      svg += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"3\" fill=\"{}\"/>\n", x + 14.0,
                         y, e.colour);
    } else {
      svg += fmt::format(
          "<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{2:.1f}\" y2=\"{1:.1f}\" stroke=\"{3}\" "
          "stroke-width=\"2\"{4}/>\n",
          x, y, x + 28.0, e.colour, e.dashed ? " stroke-dasharray=\"6,4\"" : "");
    }
    svg += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\">{}</text>\n", x + 34.0, y + 4.0,
                       Escape(e.label));
  }
  svg += "</svg>\n";
  return svg;
}

namespace {

/// The time intervals a record's /coverage marks as beyond its model grid's
/// pose box in any coordinate (docs/extension.md, "Coverage").
std::vector<Span> BeyondTheGrid(const core::TrajectoryRecord& rec, const std::string& colour) {
  std::vector<Span> out;
  const auto it = rec.aux.find("coverage");
  if (it == rec.aux.end() || it->second.rows == 0) return out;
  const core::AuxTable& c = it->second;
  const std::vector<double>& t = c.column("t_s");
  std::vector<const std::vector<double>*> excursion;
  for (const std::string& name : c.column_names)
    if (name.find("_excursion_") != std::string::npos) excursion.push_back(&c.column(name));
  std::optional<double> start;
  for (std::size_t k = 0; k < c.rows; ++k) {
    bool outside = false;
    for (const auto* e : excursion) outside = outside || (*e)[k] > 0.0;
    if (outside && !start) start = k > 0 ? t[k - 1] : t[k];
    if ((!outside || k + 1 == c.rows) && start) {
      out.push_back({*start, t[k], colour, 0.12});
      start.reset();
    }
  }
  return out;
}

}  // namespace

Figure TrajectoryFigure(const std::vector<LabelledRecord>& records, std::string title) {
  Figure fig;
  fig.title = title.empty() ? "store trajectory relative to the flight axes" : std::move(title);
  struct Quantity {
    const char* column;
    const char* band_stem;
    const char* title;
    const char* unit;
  };
  const std::array<Quantity, 6> quantities = {{{"x_ft", "x", "x (X_F)", "ft"},
                                               {"y_ft", "y", "y (Y_F)", "ft"},
                                               {"z_ft", "z", "z (Z_F, down)", "ft"},
                                               {"psi_deg", "psi", "psi (yaw)", "deg"},
                                               {"theta_deg", "theta", "theta (pitch)", "deg"},
                                               {"phi_deg", "phi", "phi (roll)", "deg"}}};
  fig.panels.resize(quantities.size());
  for (std::size_t q = 0; q < quantities.size(); ++q) {
    fig.panels[q].title = quantities[q].title;
    fig.panels[q].x_label = "t, s";
    fig.panels[q].y_label = fmt::format("{}, {}", quantities[q].band_stem, quantities[q].unit);
  }
  for (std::size_t r = 0; r < records.size(); ++r) {
    const core::TrajectoryRecord& rec = records[r].record;
    const std::string colour = kPalette[r % kPalette.size()];
    const std::vector<double>& t = rec.column("t_s");
    bool any_extension = false, any_other = false;
    for (std::size_t q = 0; q < quantities.size(); ++q) {
      const std::vector<double>& y = rec.column(quantities[q].column);
      // Split into runs of one kind (extension or not), sharing the boundary point.
      std::size_t start = 0;
      while (start < rec.size()) {
        const bool ext = rec.sources[start] == "extension";
        std::size_t end = start;
        while (end + 1 < rec.size() && (rec.sources[end + 1] == "extension") == ext) ++end;
        Series s;
        s.colour = colour;
        s.dashed = ext;
        const std::size_t from = start > 0 ? start - 1 : start;
        s.x.assign(t.begin() + static_cast<std::ptrdiff_t>(from),
                   t.begin() + static_cast<std::ptrdiff_t>(end + 1));
        s.y.assign(y.begin() + static_cast<std::ptrdiff_t>(from),
                   y.begin() + static_cast<std::ptrdiff_t>(end + 1));
        fig.panels[q].series.push_back(std::move(s));
        (ext ? any_extension : any_other) = true;
        start = end + 1;
      }
      const auto band = rec.aux.find("band");
      if (band != rec.aux.end() && band->second.rows > 0) {
        const core::AuxTable& b = band->second;
        const std::string stem = quantities[q].band_stem;
        const std::string unit = quantities[q].unit;
        Band shaded;
        shaded.colour = colour;
        shaded.x = b.column("t_s");
        shaded.lo = b.column(stem + "_p025_" + unit);
        shaded.hi = b.column(stem + "_p975_" + unit);
        fig.panels[q].bands.insert(fig.panels[q].bands.begin(), std::move(shaded));
      }
    }
    const std::string& label = records[r].label;
    if (any_other) {
      const std::string what = rec.size() && rec.sources.front() == "rig" ? "captive (rig)"
                                                                           : rec.sources.front();
      fig.legend.push_back({any_extension ? label + ": " + what : label, colour, false});
    }
    if (any_extension) fig.legend.push_back({label + ": extension", colour, true});
    if (rec.aux.count("band") && rec.aux.at("band").rows > 0) {
      fig.legend.push_back({label + ": 95 % band", colour, false, true});
    }
    const std::vector<Span> outside = BeyondTheGrid(rec, colour);
    for (Panel& p : fig.panels) p.spans.insert(p.spans.end(), outside.begin(), outside.end());
    if (!outside.empty()) {
      fig.legend.push_back({label + ": beyond the model grid's data (shaded)", colour, false, true});
    }
  }
  return fig;
}

Figure EnvelopeFigure(const sweep::SweepTable& table, std::string title) {
  // A study of one parameter has no second envelope key: its cases are drawn
  // against their miss distance instead (issue 18: "envelope key ''").
  const bool one_parameter = table.envelope[1].empty();
  std::array<std::size_t, 2> axis{};
  for (std::size_t k = 0; k < (one_parameter ? 1 : 2); ++k) {
    const auto it = std::find(table.parameter_keys.begin(), table.parameter_keys.end(),
                              table.envelope[k]);
    if (it == table.parameter_keys.end()) {
      throw std::invalid_argument(fmt::format("envelope key '{}' is not a parameter of the study",
                                              table.envelope[k]));
    }
    axis[k] = static_cast<std::size_t>(it - table.parameter_keys.begin());
  }
  Markers safe{{}, {}, "#2ca02c", 'o'}, unsafe{{}, {}, "#d62728", 'x'};
  for (const sweep::CaseResult& c : table.cases) {
    Markers& m = c.safe() ? safe : unsafe;
    m.x.push_back(c.inputs.at(axis[0]));
    m.y.push_back(one_parameter ? c.miss_distance_ft : c.inputs.at(axis[1]));
  }
  Figure fig;
  fig.title = title.empty() ? "release envelope" : std::move(title);
  fig.columns = 1;
  fig.panel_width = 640.0;
  fig.panel_height = 440.0;
  Panel panel;
  panel.title = fmt::format("{} safe, {} unsafe of {} cases", safe.x.size(), unsafe.x.size(),
                            table.cases.size());
  panel.x_label = table.envelope[0];
  panel.y_label = one_parameter ? "miss distance, ft" : table.envelope[1];
  panel.markers = {safe, unsafe};
  fig.panels.push_back(std::move(panel));
  fig.legend = {{"safe", safe.colour, false, false, 'o'}, {"unsafe", unsafe.colour, false, false, 'x'}};
  return fig;
}

}  // namespace storesep::plot
