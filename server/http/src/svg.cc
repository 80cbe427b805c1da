#include "svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "http_util.h"

namespace servobench::server::http {
namespace {

constexpr int kLeft = 56, kRight = 12, kTop = 26, kBottom = 40;

std::string Fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}
std::string Label(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", std::abs(v) < 1e-12 ? 0.0 : v);
  return buf;
}

struct Frame {
  double x0, x1, y0, y1;
  int w, h;
  bool y_down;
  double X(double x) const { return kLeft + (x - x0) / (x1 - x0) * (w - kLeft - kRight); }
  double Y(double y) const {
    const double f = (y - y0) / (y1 - y0);
    return y_down ? kTop + f * (h - kTop - kBottom) : h - kBottom - f * (h - kTop - kBottom);
  }
};

void Widen(double& lo, double& hi) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) {
    lo = 0;
    hi = 1;
  }
  if (hi - lo < 1e-12) {
    lo -= 0.5;
    hi += 0.5;
  }
}

std::string Open(const Frame& f, const std::string& title) {
  std::string s = "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"chart\" width=\"" + std::to_string(f.w) +
                  "\" height=\"" + std::to_string(f.h) + "\" viewBox=\"0 0 " + std::to_string(f.w) + " " +
                  std::to_string(f.h) + "\" role=\"img\"><title>" + HtmlEscape(title) + "</title>";
  s += "<text x=\"" + std::to_string(kLeft) + "\" y=\"16\" class=\"ct\">" + HtmlEscape(title) + "</text>";
  return s;
}

std::string Axes(const Frame& f, const std::string& x_label, const std::string& y_label, bool y_ticks = true) {
  std::string s;
  const std::string plot_box = "<rect x=\"" + std::to_string(kLeft) + "\" y=\"" + std::to_string(kTop) + "\" width=\"" +
                               std::to_string(f.w - kLeft - kRight) + "\" height=\"" +
                               std::to_string(f.h - kTop - kBottom) + "\" class=\"frame\"/>";
  s += plot_box;
  for (double t : NiceTicks(f.x0, f.x1, 6)) {
    s += "<line x1=\"" + Fmt(f.X(t)) + "\" x2=\"" + Fmt(f.X(t)) + "\" y1=\"" + std::to_string(kTop) + "\" y2=\"" +
         std::to_string(f.h - kBottom) + "\" class=\"grid\"/>";
    s += "<text x=\"" + Fmt(f.X(t)) + "\" y=\"" + std::to_string(f.h - kBottom + 14) +
         "\" class=\"tick\" text-anchor=\"middle\">" + Label(t) + "</text>";
  }
  for (double t : y_ticks ? NiceTicks(f.y0, f.y1, 5) : std::vector<double>()) {
    s += "<line x1=\"" + std::to_string(kLeft) + "\" x2=\"" + std::to_string(f.w - kRight) + "\" y1=\"" + Fmt(f.Y(t)) +
         "\" y2=\"" + Fmt(f.Y(t)) + "\" class=\"grid\"/>";
    s += "<text x=\"" + std::to_string(kLeft - 4) + "\" y=\"" + Fmt(f.Y(t) + 4) +
         "\" class=\"tick\" text-anchor=\"end\">" + Label(t) + "</text>";
  }
  s += "<text x=\"" + std::to_string((f.w + kLeft) / 2) + "\" y=\"" + std::to_string(f.h - 6) +
       "\" class=\"axis\" text-anchor=\"middle\">" + HtmlEscape(x_label) + "</text>";
  s += "<text transform=\"translate(12," + std::to_string((f.h) / 2) + ") rotate(-90)\" class=\"axis\" "
       "text-anchor=\"middle\">" + HtmlEscape(y_label) + "</text>";
  return s;
}

std::string Polylines(const Frame& f, const Series& series) {
  std::string s, points;
  const std::string style = "fill=\"none\" stroke=\"" + HtmlEscape(series.color) + "\" stroke-width=\"1.5\"" +
                            (series.dashed ? " stroke-dasharray=\"5,3\"" : "");
  const auto flush = [&] {
    if (!points.empty()) s += "<polyline " + style + " points=\"" + points + "\"/>";
    points.clear();
  };
  for (std::size_t i = 0; i < series.x.size() && i < series.y.size(); ++i) {
    if (!std::isfinite(series.x[i]) || !std::isfinite(series.y[i])) {
      flush();
      continue;
    }
    points += Fmt(f.X(series.x[i])) + "," + Fmt(f.Y(series.y[i])) + " ";
  }
  flush();
  return s;
}

}  // namespace

std::vector<double> NiceTicks(double lo, double hi, int count) {
  std::vector<double> out;
  if (!(hi > lo) || count < 1) return out;
  const double raw = (hi - lo) / count;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  for (double t = std::ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) out.push_back(t);
  return out;
}

std::string LinePlot(const PlotSpec& spec) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const Series& s : spec.series) {
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]);
      y1 = std::max(y1, s.y[i]);
    }
  }
  Frame f{spec.x_min.value_or(x0), spec.x_max.value_or(x1), spec.y_min.value_or(y0), spec.y_max.value_or(y1),
          spec.width, spec.height, spec.y_down};
  Widen(f.x0, f.x1);
  Widen(f.y0, f.y1);
  std::string s = Open(f, spec.title) + Axes(f, spec.x_label, spec.y_label);
  for (double m : spec.x_marks) {
    if (m <= f.x0 || m >= f.x1) continue;
    s += "<line x1=\"" + Fmt(f.X(m)) + "\" x2=\"" + Fmt(f.X(m)) + "\" y1=\"" + std::to_string(kTop) + "\" y2=\"" +
         std::to_string(spec.height - kBottom) + "\" class=\"mark\"/>";
  }
  for (const Series& series : spec.series) s += Polylines(f, series);
  for (const auto& c : spec.crosses) {
    s += "<path d=\"M" + Fmt(f.X(c[0]) - 5) + "," + Fmt(f.Y(c[1]) - 5) + "l10,10m0,-10l-10,10\" class=\"goal\"/>";
  }
  double lx = kLeft + 8;
  for (const Series& series : spec.series) {
    if (series.label.empty()) continue;
    s += "<rect x=\"" + Fmt(lx) + "\" y=\"" + std::to_string(kTop + 6) + "\" width=\"10\" height=\"3\" fill=\"" +
         HtmlEscape(series.color) + "\"/><text x=\"" + Fmt(lx + 14) + "\" y=\"" + std::to_string(kTop + 11) +
         "\" class=\"legend\">" + HtmlEscape(series.label) + "</text>";
    lx += 24 + 6.5 * static_cast<double>(series.label.size());
  }
  return s + "</svg>";
}

std::string Histogram(const std::string& title, const std::string& x_label, const std::vector<double>& values,
                      int bins) {
  std::vector<double> finite;
  for (double v : values) {
    if (std::isfinite(v)) finite.push_back(v);
  }
  std::sort(finite.begin(), finite.end());
  // Up to the 99th percentile: a few outliers would squeeze the rest into one bar; they count in the last bin.
  double lo = finite.empty() ? 0.0 : finite.front();
  double hi = finite.empty() ? 1.0 : finite[std::min(finite.size() - 1, finite.size() * 99 / 100)];
  Widen(lo, hi);
  bins = std::max(1, bins);
  std::vector<int> counts(static_cast<std::size_t>(bins), 0);
  for (double v : finite) {
    const int b = std::clamp(static_cast<int>((v - lo) / (hi - lo) * bins), 0, bins - 1);
    ++counts[static_cast<std::size_t>(b)];
  }
  const int top = std::max(1, *std::max_element(counts.begin(), counts.end()));
  Frame f{lo, hi, 0.0, static_cast<double>(top), 560, 260, false};
  std::string s = Open(f, title) + Axes(f, x_label, "ticks");
  for (int b = 0; b < bins; ++b) {
    const double a = lo + (hi - lo) * b / bins, z = lo + (hi - lo) * (b + 1) / bins;
    const double y = f.Y(counts[static_cast<std::size_t>(b)]);
    s += "<rect class=\"bar\" x=\"" + Fmt(f.X(a)) + "\" y=\"" + Fmt(y) + "\" width=\"" +
         Fmt(std::max(0.5, f.X(z) - f.X(a) - 1)) + "\" height=\"" + Fmt(f.Y(0) - y) + "\"><title>" + Label(a) + "–" +
         Label(z) + ": " + std::to_string(counts[static_cast<std::size_t>(b)]) + "</title></rect>";
  }
  return s + "</svg>";
}

std::string BoxPlot(const std::string& title, const std::string& x_label, const std::vector<Box>& boxes) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Box& b : boxes) {
    for (double v : {b.low, b.mid, b.high}) {
      if (!std::isfinite(v)) continue;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  Widen(lo, hi);
  const int row = 28;
  Frame f{lo, hi, 0.0, static_cast<double>(boxes.size()), 560, kTop + kBottom + row * static_cast<int>(boxes.size()),
          true};
  std::string s = Open(f, title) + Axes(f, x_label, "", /*y_ticks=*/false);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const Box& b = boxes[i];
    const double y = kTop + row * static_cast<double>(i) + 12;  // the label above its box
    s += "<text x=\"" + std::to_string(kLeft + 4) + "\" y=\"" + Fmt(y - 2) + "\" class=\"legend\">" +
         HtmlEscape(b.label) + "</text>";
    if (!std::isfinite(b.low) || !std::isfinite(b.high)) continue;
    s += "<rect class=\"box\" x=\"" + Fmt(f.X(b.low)) + "\" y=\"" + Fmt(y) + "\" width=\"" +
         Fmt(std::max(1.0, f.X(b.high) - f.X(b.low))) + "\" height=\"12\"><title>p5 " + Label(b.low) + ", p50 " +
         Label(b.mid) + ", p95 " + Label(b.high) + "</title></rect>";
    if (std::isfinite(b.mid)) {
      s += "<line class=\"median\" x1=\"" + Fmt(f.X(b.mid)) + "\" x2=\"" + Fmt(f.X(b.mid)) + "\" y1=\"" + Fmt(y) +
           "\" y2=\"" + Fmt(y + 12) + "\"/>";
    }
  }
  return s + "</svg>";
}

}  // namespace servobench::server::http
