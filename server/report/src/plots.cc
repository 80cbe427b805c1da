// PNG plots of a run, drawn by gnuplot (axes,
// legends and labels come for free; no hand-rolled axis code).
//
// One gnuplot process renders the plots of several vehicles from one script
// with inline datablocks (a temporary file in the output directory, deleted
// after); with many vehicles up to four processes run in parallel
// (gnuplot's PNG rendering, not our formatting, dominates: ~25 ms a plot).
// Each process's stderr goes to a temporary file that is read on failure and
// always deleted.
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "servobench/server/report/outputs.h"
#include "detection_plot.h"
#include "gnuplot.h"

namespace servobench::server {
namespace {

using internal::GnuplotOnPath;
using internal::GpNum;
using internal::GpQuote;
using internal::NoData;
using internal::RunGnuplotScript;

namespace fs = std::filesystem;

constexpr std::size_t kMaxPointsPerCurve = 2000;
constexpr int kMaxProcesses = 4;

// Tick indices to plot: every k-th plus the last, at most kMaxPointsPerCurve (+1).
std::vector<std::size_t> Decimate(std::size_t n) {
  std::vector<std::size_t> idx;
  if (n == 0) return idx;
  const std::size_t stride = (n + kMaxPointsPerCurve - 1) / kMaxPointsPerCurve;
  idx.reserve(n / stride + 2);
  for (std::size_t k = 0; k < n; k += stride) idx.push_back(k);
  if (idx.back() != n - 1) idx.push_back(n - 1);
  return idx;
}

struct Datablock {
  std::string name;   // "$fe"
  std::string text;
  bool any_finite = false;
  void Begin(std::string n) {
    name = std::move(n);
    text = name + " << EOD\n";
    any_finite = false;
  }
  void Value(double x, bool first_in_row) {
    if (!first_in_row) text += ' ';
    GpNum(text, x);
    any_finite = any_finite || std::isfinite(x);
  }
  // An abscissa (time): does not count as data.
  void Key(double x) { GpNum(text, x); }
  void EndRow() { text += '\n'; }
  void End() { text += "EOD\n"; }
};

const VehicleMetrics* MetricsFor(const RunMetrics& metrics, std::size_t index, const std::string& name) {
  if (index < metrics.vehicles.size() && metrics.vehicles[index].name == name) return &metrics.vehicles[index];
  for (const VehicleMetrics& v : metrics.vehicles) {
    if (v.name == name) return &v;
  }
  return nullptr;
}

// Segment starts as dashed vertical lines with the segment name (and status).
// Labels sit in rows under the top border; a label goes to the first row
// where it does not run into the previous label of that row. The width of a
// label is estimated in time units from its length (font 8 in a plot about
// 950 px wide: 6 px a character), so segments that start close together
// (hold at 0 s, x_away at 5 s of an 80 s flight) stack instead of overlapping.
void SegmentMarks(std::string& s, const VehicleRecording& v, const VehicleMetrics* vm) {
  constexpr double kCharFraction = 6.0 / 950.0;  // of the x range, per character
  constexpr int kRows = 4;
  const double span = v.ticks.empty() ? 0.0 : std::max(v.ticks.back().t_s - v.ticks.front().t_s, 1e-9);
  std::array<double, kRows> row_free_from;
  row_free_from.fill(-std::numeric_limits<double>::infinity());
  int tag = 1;
  for (std::size_t i = 0; i < v.segments.size(); ++i) {
    const SegmentRecord& seg = v.segments[i];
    std::string t;
    GpNum(t, seg.start_time_s);
    if (i > 0) {
      s += "set arrow " + std::to_string(tag) + " from " + t + ", graph 0 to " + t +
           ", graph 1 nohead dt 2 lc rgb 'gray40'\n";
    }
    std::string label = seg.name;
    if (vm != nullptr && i < vm->segments.size()) label += " (" + vm->segments[i].status + ")";
    int row = 0;
    while (row + 1 < kRows && row_free_from[row] > seg.start_time_s) ++row;
    row_free_from[row] = seg.start_time_s + span * kCharFraction * static_cast<double>(label.size() + 2);
    std::string y;
    GpNum(y, 0.96 - 0.05 * row);
    s += "set label " + std::to_string(tag) + " " + GpQuote(label) + " at " + t + ", graph " + y +
         " left offset 0.5, 0 font ',8' tc rgb 'gray20'\n";
    ++tag;
  }
}

std::string Title(const VehicleRecording& v, const VehicleMetrics* vm, const std::string& what) {
  std::string t = v.name + ": " + what;
  if (vm != nullptr) t += "  [" + vm->status + "]";
  return GpQuote(t);
}

void FeatureErrorPlot(std::string& s, const VehicleRecording& v, const VehicleMetrics* vm, const fs::path& png,
                      const std::vector<std::size_t>& idx) {
  s += "reset\nset output " + GpQuote(png.string()) + "\nset title " + Title(v, vm, "feature pixel error") +
       "\nset xlabel 't (s)'\nset ylabel 'pixel error (px)'\nset grid\nset key outside right top\n";
  const bool has_pixels = v.num_points > 0 && v.feature_px.size() >= v.ticks.size() * static_cast<std::size_t>(v.num_points);
  Datablock d;
  d.Begin("$fe");
  for (std::size_t k : idx) {
    const TickRecord& r = v.ticks[k];
    d.Key(r.t_s);
    const SegmentRecord* seg = (r.segment >= 0 && static_cast<std::size_t>(r.segment) < v.segments.size())
                                   ? &v.segments[static_cast<std::size_t>(r.segment)]
                                   : nullptr;
    for (int i = 0; i < v.num_points; ++i) {
      double err = std::nan("");
      if (has_pixels && seg != nullptr && static_cast<std::size_t>(i) < seg->goal_px.size()) {
        err = (v.pixel(static_cast<std::int64_t>(k), i) - seg->goal_px[static_cast<std::size_t>(i)]).norm();
      }
      d.Value(err, false);
    }
    d.Value(r.feature_rms_px, false);
    d.EndRow();
  }
  d.End();
  if (idx.empty() || !d.any_finite) {
    NoData(s, idx.empty() ? "no ticks recorded" : "no feature in view");
    return;
  }
  s += d.text;
  std::string t0, t1;
  GpNum(t0, v.ticks[idx.front()].t_s);
  GpNum(t1, v.ticks[idx.back()].t_s);
  if (v.ticks[idx.front()].t_s < v.ticks[idx.back()].t_s) s += "set xrange [" + t0 + ":" + t1 + "]\n";
  s += "set yrange [0:*]\n";
  SegmentMarks(s, v, vm);
  s += "plot ";
  for (int i = 0; i < v.num_points; ++i) {
    s += "$fe using 1:" + std::to_string(i + 2) + " with lines lw 1.5 title 'feature " + std::to_string(i) + "', ";
  }
  s += "$fe using 1:" + std::to_string(v.num_points + 2) + " with lines lw 2 lc rgb 'black' dt 3 title 'rms'\n";
}

void VelocityPlot(std::string& s, const VehicleRecording& v, const VehicleMetrics* vm, const fs::path& png,
                  const std::vector<std::size_t>& idx) {
  s += "reset\nset output " + GpQuote(png.string()) + "\nset title " + Title(v, vm, "velocity vs reference (world)") +
       "\nset xlabel 't (s)'\nset ylabel 'velocity (m/s)'\nset grid\nset key outside right top\n";
  Datablock d;
  d.Begin("$vel");
  for (std::size_t k : idx) {
    const TickRecord& r = v.ticks[k];
    d.Key(r.t_s);
    for (int i = 0; i < 3; ++i) d.Value(r.v_W_mps[i], false);
    for (int i = 0; i < 3; ++i) d.Value(r.v_ref_W_mps[i], false);
    d.EndRow();
  }
  d.End();
  if (idx.empty() || !d.any_finite) {
    NoData(s, "no ticks recorded");
    return;
  }
  s += d.text;
  if (v.ticks[idx.front()].t_s < v.ticks[idx.back()].t_s) {
    std::string t0, t1;
    GpNum(t0, v.ticks[idx.front()].t_s);
    GpNum(t1, v.ticks[idx.back()].t_s);
    s += "set xrange [" + t0 + ":" + t1 + "]\n";
  }
  SegmentMarks(s, v, vm);
  const char* axis[3] = {"x", "y", "z"};
  const char* color[3] = {"'#1f77b4'", "'#d62728'", "'#2ca02c'"};
  s += "plot ";
  for (int i = 0; i < 3; ++i) {
    s += std::string("$vel using 1:") + std::to_string(i + 2) + " with lines lw 1.5 lc rgb " + color[i] +
         " title 'v_" + axis[i] + "', ";
    s += std::string("$vel using 1:") + std::to_string(i + 5) + " with lines lw 1.5 dt 2 lc rgb " + color[i] +
         " title 'v_ref_" + axis[i] + "'" + (i < 2 ? ", " : "\n");
  }
}

// One colour per segment's goal marker, cycling.
constexpr const char* kGoalColors[] = {"'#9467bd'", "'#8c564b'", "'#e377c2'", "'#7f7f7f'", "'#bcbd22'", "'#17becf'"};

// $img: the decimated pixel tracks (u_i v_i per feature, per row).
Datablock PixelTracks(const VehicleRecording& v, const std::vector<std::size_t>& idx, bool has_pixels) {
  Datablock tracks;
  tracks.Begin("$img");
  if (has_pixels) {
    for (std::size_t k : idx) {
      for (int i = 0; i < v.num_points; ++i) {
        const Eigen::Vector2d& px = v.pixel(static_cast<std::int64_t>(k), i);
        tracks.Value(px.x(), i == 0);
        tracks.Value(px.y(), false);
      }
      tracks.EndRow();
    }
  }
  tracks.End();
  return tracks;
}

// Each feature's first pixel in view (not decimated); NaN if never in view.
std::vector<Eigen::Vector2d> FirstInView(const VehicleRecording& v, bool has_pixels) {
  std::vector<Eigen::Vector2d> start(static_cast<std::size_t>(std::max(v.num_points, 0)),
                                     Eigen::Vector2d::Constant(std::nan("")));
  if (!has_pixels) return start;
  for (int i = 0; i < v.num_points; ++i) {
    for (std::size_t k = 0; k < v.ticks.size(); ++k) {
      const Eigen::Vector2d& px = v.pixel(static_cast<std::int64_t>(k), i);
      if (px.allFinite()) {
        start[static_cast<std::size_t>(i)] = px;
        break;
      }
    }
  }
  return start;
}

// $marks: index 0 the starts, index 1 + j the goals of segment j.
Datablock StartAndGoalMarks(const VehicleRecording& v, const std::vector<Eigen::Vector2d>& start) {
  Datablock marks;
  marks.Begin("$marks");
  for (const Eigen::Vector2d& p : start) {
    marks.Value(p.x(), true);
    marks.Value(p.y(), false);
    marks.EndRow();
  }
  if (start.empty()) marks.text += "NaN NaN\n";
  for (const SegmentRecord& seg : v.segments) {
    marks.text += "\n\n";
    for (const Eigen::Vector2d& g : seg.goal_px) {
      marks.Value(g.x(), true);
      marks.Value(g.y(), false);
      marks.EndRow();
    }
    if (seg.goal_px.empty()) marks.text += "NaN NaN\n";
  }
  marks.End();
  return marks;
}

void ImagePlanePlot(std::string& s, const VehicleRecording& v, const VehicleMetrics* vm, const fs::path& png,
                    const std::vector<std::size_t>& idx) {
  const int w = v.image_width_px > 0 ? v.image_width_px : 1280;
  const int h = v.image_height_px > 0 ? v.image_height_px : 720;
  s += "reset\nset output " + GpQuote(png.string()) + "\nset title " +
       Title(v, vm, "image-plane feature tracks (" + std::to_string(w) + "x" + std::to_string(h) + ")") +
       "\nset xlabel 'u (px)'\nset ylabel 'v (px)'\nset grid\nset key outside right top\nset size ratio -1\n"
       "set xrange [0:" + std::to_string(w) + "]\nset yrange [" + std::to_string(h) + ":0]\n";
  const bool has_pixels = v.num_points > 0 && v.feature_px.size() >= v.ticks.size() * static_cast<std::size_t>(v.num_points);
  const Datablock tracks = PixelTracks(v, idx, has_pixels);
  const Datablock marks = StartAndGoalMarks(v, FirstInView(v, has_pixels));
  if (!tracks.any_finite && !marks.any_finite) {
    s += "set label 99 'no feature in view' at graph 0.5, graph 0.5 center\nplot NaN notitle\n";
    return;
  }
  s += tracks.text;
  s += marks.text;
  std::vector<std::string> clauses;
  if (tracks.any_finite) {
    for (int i = 0; i < v.num_points; ++i) {
      clauses.push_back("$img using " + std::to_string(2 * i + 1) + ":" + std::to_string(2 * i + 2) +
                        " with lines lw 1.5 title 'feature " + std::to_string(i) + "'");
    }
    clauses.push_back("$marks index 0 using 1:2 with points pt 7 ps 1.5 lc rgb 'black' title 'start'");
  }
  for (std::size_t j = 0; j < v.segments.size(); ++j) {
    clauses.push_back("$marks index " + std::to_string(j + 1) + " using 1:2 with points pt 2 ps 2.5 lw 2 lc rgb " +
                      kGoalColors[j % 6] + " title " + GpQuote("goal: " + v.segments[j].name));
  }
  s += "plot ";
  for (std::size_t c = 0; c < clauses.size(); ++c) s += clauses[c] + (c + 1 < clauses.size() ? ", " : "\n");
}

void AddPoint(Datablock& d, const Eigen::Vector3d& p) {
  d.Value(p.x(), true);
  d.Value(p.y(), false);
  d.Value(p.z(), false);
  d.EndRow();
}

// $path (the decimated positions) and $goals (index 0 the start, then one
// goal per segment), as gnuplot datablocks.
std::string PathDatablocks(const VehicleRecording& v, const std::vector<std::size_t>& idx) {
  Datablock d;
  d.Begin("$path");
  for (std::size_t k : idx) AddPoint(d, v.ticks[k].p_W_m);
  d.End();
  Datablock g;
  g.Begin("$goals");
  AddPoint(g, v.ticks.front().p_W_m);
  for (const SegmentRecord& seg : v.segments) {
    g.text += "\n\n";
    AddPoint(g, seg.goal_p_W_m);
  }
  g.End();
  return d.text + g.text;
}

// The world-frame box of the path and the goals ([0, 1]^3 when nothing is finite).
std::pair<Eigen::Vector3d, Eigen::Vector3d> PathBox(const VehicleRecording& v, const std::vector<std::size_t>& idx) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  auto extend = [&](const Eigen::Vector3d& p) {
    if (!p.allFinite()) return;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  for (std::size_t k : idx) extend(v.ticks[k].p_W_m);
  for (const SegmentRecord& seg : v.segments) extend(seg.goal_p_W_m);
  if (!(lo.array() <= hi.array()).all()) {
    lo.setZero();
    hi.setOnes();
  }
  return {lo, hi};
}

// The x and y ranges of a panel of world axes a and b: equal scale (true
// geometry), but each axis spans at least half the other and 0.2 m, so a
// straight move does not collapse the panel to a line.
std::string PanelRanges(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, int a, int b) {
  const double ca = 0.5 * (lo[a] + hi[a]), cb = 0.5 * (lo[b] + hi[b]);
  double sa = hi[a] - lo[a], sb = hi[b] - lo[b];
  const double big = std::max({sa, sb, 0.2});
  sa = std::max(sa, 0.5 * big) * 1.15;
  sb = std::max(sb, 0.5 * big) * 1.15;
  std::string r;
  r += "set xrange [";
  GpNum(r, ca - 0.5 * sa);
  r += ":";
  GpNum(r, ca + 0.5 * sa);
  r += "]\nset yrange [";
  GpNum(r, cb - 0.5 * sb);
  r += ":";
  GpNum(r, cb + 0.5 * sb);
  r += "]\n";
  return r;
}

void PathPlot(std::string& s, const VehicleRecording& v, const VehicleMetrics* vm, const fs::path& png,
              const std::vector<std::size_t>& idx) {
  s += "reset\nset output " + GpQuote(png.string()) + "\n";
  if (idx.empty()) {
    s += "set title " + Title(v, vm, "path") + "\n";
    NoData(s, "no ticks recorded");
    return;
  }
  s += PathDatablocks(v, idx);
  s += "set multiplot layout 1,2 title " + Title(v, vm, "path (world frame)") + "\n";
  const char* panels[2][3] = {{"from above (x-y)", "y (m)", "2"}, {"from the side (x-z)", "z (m)", "3"}};
  const auto [lo, hi] = PathBox(v, idx);
  for (int p = 0; p < 2; ++p) {
    s += std::string("set title '") + panels[p][0] + "'\nset xlabel 'x (m)'\nset ylabel '" + panels[p][1] +
         "'\nset grid\nset size ratio -1\nset key below\n" + PanelRanges(lo, hi, 0, p == 0 ? 1 : 2);
    const std::string col = panels[p][2];
    s += "plot $path using 1:" + col + " with lines lw 1.5 lc rgb '#1f77b4' title 'path', "
         "$goals index 0 using 1:" + col + " with points pt 7 ps 1.5 lc rgb 'black' title 'start'";
    for (std::size_t j = 0; j < v.segments.size(); ++j) {
      s += ", $goals index " + std::to_string(j + 1) + " using 1:" + col + " with points pt 2 ps 2.5 lw 2 lc rgb " +
           kGoalColors[j % 6] + " title " + GpQuote("goal: " + v.segments[j].name);
    }
    s += "\n";
  }
  s += "unset multiplot\n";
}

struct PlotFiles {
  fs::path feature_error, velocity, image_plane, path, detection;
};

PlotFiles FilesFor(const fs::path& dir, const VehicleRecording& v) {
  const std::string base = FileSafeName(v.name);
  return {dir / (base + "_feature_error.png"), dir / (base + "_velocity.png"), dir / (base + "_image_plane.png"),
          dir / (base + "_path.png"), dir / (base + "_detection.png")};
}

std::string VehicleScript(const VehicleRecording& v, const VehicleMetrics* vm, const PlotFiles& files) {
  const std::vector<std::size_t> idx = Decimate(v.ticks.size());
  std::string s;
  s.reserve(idx.size() * 200 + 8192);
  s += "set terminal pngcairo size 1100,650 noenhanced font 'sans,10'\n";
  FeatureErrorPlot(s, v, vm, files.feature_error, idx);
  VelocityPlot(s, v, vm, files.velocity, idx);
  s += "set terminal pngcairo size 1100,700 noenhanced font 'sans,10'\n";
  ImagePlanePlot(s, v, vm, files.image_plane, idx);
  s += "set terminal pngcairo size 1300,650 noenhanced font 'sans,10'\n";
  PathPlot(s, v, vm, files.path, idx);
  if (v.rendered) internal::DetectionPlot(s, v, files.detection);
  s += "set output\nundefine $*\n";
  return s;
}

// Runs one gnuplot process over vehicles [begin, end): the script (commands
// and inline datablocks) goes to a temporary file in the output directory,
// gnuplot runs on it (internal::RunGnuplotScript, which deletes it).
// Not a pipe: gnuplot reads a piped stdin one byte per read() (measured:
// 304 k syscalls for a 304 kB script, 4x slower than the same script as a file).
Status RunGnuplot(const EpisodeRecording& rec, const RunMetrics& metrics, const fs::path& dir, std::size_t begin,
                  std::size_t end, int worker) {
  const std::string stem = ".servobench_plots_" + std::to_string(::getpid()) + "_" + std::to_string(worker);
  const fs::path script_file = dir / (stem + ".gp");
  std::error_code ec;
  bool write_failed = false;
  {
    std::FILE* f = std::fopen(script_file.c_str(), "wb");
    if (f == nullptr) return Error("plots: cannot write '" + script_file.string() + "'");
    for (std::size_t i = begin; i < end && !write_failed; ++i) {
      const VehicleRecording& v = rec.vehicles[i];
      const std::string script = VehicleScript(v, MetricsFor(metrics, i, v.name), FilesFor(dir, v));
      write_failed = std::fwrite(script.data(), 1, script.size(), f) != script.size();
    }
    write_failed = (std::fclose(f) != 0) || write_failed;
  }
  if (write_failed) {
    fs::remove(script_file, ec);
    return Error("plots: cannot write '" + script_file.string() + "'");
  }
  return internal::RunGnuplotScript(script_file);
}

}  // namespace

Status WritePlots(const EpisodeRecording& recording, const RunMetrics& metrics,
                                      const fs::path& dir) {
  if (!GnuplotOnPath()) return Error("plots: gnuplot not found; install gnuplot-nox");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    return Error("plots: cannot create directory '" + dir.string() + "'" + (ec ? ": " + ec.message() : std::string()));
  }
  // Probe that the directory is writable before starting gnuplot, for a clear message.
  {
    const fs::path probe = dir / (".servobench_probe_" + std::to_string(::getpid()));
    std::FILE* f = std::fopen(probe.c_str(), "wb");
    if (f == nullptr) return Error("plots: cannot write to directory '" + dir.string() + "'");
    std::fclose(f);
    fs::remove(probe, ec);
  }
  const std::size_t n = recording.vehicles.size();
  if (n == 0) return {};
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t workers = std::min<std::size_t>({n, static_cast<std::size_t>(kMaxProcesses), hw});
  std::vector<Status> errors(workers);
  {
    std::vector<std::thread> threads;
    threads.reserve(workers);
    for (std::size_t w = 0; w < workers; ++w) {
      const std::size_t begin = n * w / workers, end = n * (w + 1) / workers;
      threads.emplace_back([&, w, begin, end] {
        errors[w] = RunGnuplot(recording, metrics, dir, begin, end, static_cast<int>(w));
      });
    }
    for (std::thread& t : threads) t.join();
  }
  for (const Status& e : errors) {
    if (!e) return e;
  }
  for (const VehicleRecording& v : recording.vehicles) {
    const PlotFiles f = FilesFor(dir, v);
    for (const fs::path* p : {&f.feature_error, &f.velocity, &f.image_plane, &f.path}) {
      if (!fs::exists(*p, ec) || fs::file_size(*p, ec) == 0) {
        return Error("plots: gnuplot did not write '" + p->string() + "'");
      }
    }
  }
  return {};
}



}  // namespace servobench::server
