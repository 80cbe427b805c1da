// Charts of the dashboard as inline SVG, drawn by the server (no script, no
// charting library: a page works offline and in any browser). Every label
// is HTML-escaped. Non-finite values break a line (a gap), never a NaN in
// the SVG.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace servobench::server::http {

struct Series {
  std::string label;
  std::string color;        // CSS colour
  std::vector<double> x, y;
  bool dashed = false;
  bool points = false;      // dots at the ends (image-plane tracks: start hollow, end filled)
};

struct PlotSpec {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  std::optional<double> x_min, x_max, y_min, y_max;  // automatic when absent
  bool y_down = false;            // image coordinates: y grows downwards
  std::vector<double> x_marks;    // vertical dotted lines (segment boundaries)
  std::vector<std::array<double, 2>> crosses;  // marked points (goal pixels)
  int width = 560, height = 300;
};

[[nodiscard]] std::string LinePlot(const PlotSpec& spec);

// Counts of `values` in `bins` equal bins between their min and max.
[[nodiscard]] std::string Histogram(const std::string& title, const std::string& x_label,
                                    const std::vector<double>& values, int bins);

struct Box {
  std::string label;
  double low = 0, mid = 0, high = 0;  // p5, p50, p95
};
// One horizontal box per entry from low to high with a line at mid.
[[nodiscard]] std::string BoxPlot(const std::string& title, const std::string& x_label, const std::vector<Box>& boxes);

// Round tick positions covering [lo, hi] (about `count` of them).
[[nodiscard]] std::vector<double> NiceTicks(double lo, double hi, int count);

}  // namespace servobench::server::http
