#include "detection_plot.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "gnuplot.h"

namespace servobench::server::internal {
namespace {

constexpr int kBins = 20;

// One panel pair's data: per bin (centre, detection rate, corner RMS), and per detected frame (x, corner RMS).
std::string BinnedBlock(const VehicleRecording& v, const std::string& name, double RenderedFrameRecord::*x) {
  double lo = INFINITY;
  double hi = -INFINITY;
  for (const RenderedFrameRecord& f : v.rendered_frames) {
    lo = std::min(lo, f.*x);
    hi = std::max(hi, f.*x);
  }
  const double width = hi > lo ? (hi - lo) / kBins : 1.0;
  std::vector<int> frames(kBins, 0), detected(kBins, 0), with_error(kBins, 0);
  std::vector<double> sum_sq(kBins, 0.0);
  std::string dots = "$" + name + "_dots << EOD\n";
  for (const RenderedFrameRecord& f : v.rendered_frames) {
    const int b = std::clamp(static_cast<int>((f.*x - lo) / width), 0, kBins - 1);
    ++frames[static_cast<std::size_t>(b)];
    if (!f.detected) continue;
    ++detected[static_cast<std::size_t>(b)];
    if (!std::isfinite(f.corner_rms_px)) continue;  // no reference corner (rendered_frame.cc)
    ++with_error[static_cast<std::size_t>(b)];
    sum_sq[static_cast<std::size_t>(b)] += f.corner_rms_px * f.corner_rms_px;
    GpNum(dots, f.*x);
    dots += ' ';
    GpNum(dots, f.corner_rms_px);
    dots += '\n';
  }
  std::string bins = "$" + name + "_bins << EOD\n";
  for (int b = 0; b < kBins; ++b) {
    const auto i = static_cast<std::size_t>(b);
    if (frames[i] == 0) continue;
    GpNum(bins, lo + (b + 0.5) * width);
    bins += ' ';
    GpNum(bins, static_cast<double>(detected[i]) / frames[i]);
    bins += ' ';
    GpNum(bins, with_error[i] > 0 ? std::sqrt(sum_sq[i] / with_error[i]) : NAN);
    bins += '\n';
  }
  return dots + "EOD\n" + bins + "EOD\n";
}

void Panels(std::string& s, const std::string& name, const std::string& xlabel) {
  s += "set xlabel '" + xlabel + "'\nset ylabel 'detection rate'\nset yrange [0:1.05]\nset key bottom left\n";
  s += "plot $" + name + "_bins using 1:2 with linespoints lw 2 pt 7 title 'detected / frames'\n";
  s += "set ylabel 'corner error RMS (px)'\nset yrange [0:*]\nset key top left\n";
  s += "plot $" + name + "_dots using 1:2 with dots lc rgb '#8080c0' title 'frame', $" + name +
       "_bins using 1:3 with linespoints lw 2 pt 7 lc rgb 'black' title 'bin RMS'\n";
}

}  // namespace

void DetectionPlot(std::string& s, const VehicleRecording& v, const std::filesystem::path& png) {
  s += "reset\nset terminal pngcairo size 1100,800 noenhanced font 'sans,10'\nset output " + GpQuote(png.string()) +
       "\n";
  if (v.rendered_frames.empty()) {
    NoData(s, "no rendered frames");
    return;
  }
  s += BinnedBlock(v, "dist", &RenderedFrameRecord::distance_m);
  s += BinnedBlock(v, "angle", &RenderedFrameRecord::view_angle_deg);
  s += "set multiplot layout 2,2 title " + GpQuote(v.name + ": marker detection (rendered camera)") + "\nset grid\n";
  Panels(s, "dist", "distance to the marker (m)");
  Panels(s, "angle", "viewing angle off the marker normal (deg)");
  s += "unset multiplot\n";
}

}  // namespace servobench::server::internal
