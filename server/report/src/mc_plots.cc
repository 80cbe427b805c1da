// Box plots, success-rate and sensitivity plots of a Monte Carlo run, drawn by gnuplot (report/mc_outputs.h).

#include "servobench/server/report/mc_outputs.h"

#include "gnuplot.h"
#include "mc_sensitivity_plots.h"

#include <algorithm>
#include <charconv>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <tuple>

#include <unistd.h>

namespace servobench::server {
namespace {

using internal::GnuplotOnPath;
using internal::GpNum;
using internal::GpQuote;
using internal::NoData;
using internal::RunGnuplotScript;

namespace fs = std::filesystem;
constexpr double kNaN = TrialOutcome::kNaN;

bool Finite(double x) { return std::isfinite(x); }

// Nearest-rank percentile of sorted finite values.
double Rank(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return kNaN;
  std::size_t k = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(sorted.size())));
  k = std::clamp<std::size_t>(k, 1, sorted.size());
  return sorted[k - 1];
}

std::string XTics(const std::vector<std::string>& names) {
  std::string s = "set xtics (";
  for (std::size_t i = 0; i < names.size(); ++i) {
    s += (i ? ", " : "") + GpQuote(names[i]) + " " + std::to_string(i + 1);
  }
  return s + ")\n";
}

struct MetricDef {
  const char* name;
  const char* label;
  double TrialOutcome::*field;
};

constexpr MetricDef kMetrics[] = {
    {"settle_time_s", "settle time (s)", &TrialOutcome::settle_time_s},
    {"steady_state_px", "steady-state error (px)", &TrialOutcome::steady_state_px},
    {"max_tilt_deg", "max tilt (deg)", &TrialOutcome::max_tilt_deg},
    {"solve_p50_us", "solve time p50 (us)", &TrialOutcome::solve_p50_us},
    {"solve_p99_us", "solve time p99 (us)", &TrialOutcome::solve_p99_us},
    {"solve_max_us", "solve time max (us)", &TrialOutcome::solve_max_us},
};

std::vector<fs::path> PlotFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const MetricDef& m : kMetrics) files.push_back(dir / (std::string("mc_box_") + m.name + ".png"));
  files.push_back(dir / "mc_success_rate.png");
  return files;
}

std::string PlotScript(const MonteCarloSummary& summary, const std::vector<TrialOutcome>& outcomes,
                       const std::vector<fs::path>& files) {
  const std::size_t nv = summary.variants.size();
  std::string s = "set terminal pngcairo size 900,550 noenhanced font 'sans,10'\n";
  const std::string xr = "set xrange [0.4:" + std::to_string(nv) + ".6]\n";
  for (std::size_t m = 0; m < std::size(kMetrics); ++m) {
    const MetricDef& def = kMetrics[m];
    s += "reset\nset output " + GpQuote(files[m].string()) + "\nset title " +
         GpQuote(summary.scenario + ": " + def.label + " per variant (box p25-p75, whiskers p5-p95)") +
         "\nset ylabel " + GpQuote(def.label) + "\nset grid ytics\nset key off\n";
    std::string data = "$box" + std::to_string(m) + " << EOD\n";
    bool any = false;
    for (std::size_t v = 0; v < nv; ++v) {
      std::vector<double> x;
      for (const TrialOutcome& o : outcomes) {
        if (o.variant == static_cast<int>(v) && Finite(o.*def.field)) x.push_back(o.*def.field);
      }
      std::sort(x.begin(), x.end());
      any = any || !x.empty();
      data += std::to_string(v + 1);
      for (double p : {25.0, 5.0, 95.0, 75.0, 50.0}) {
        data += ' ';
        GpNum(data, Rank(x, p));
      }
      data += '\n';
    }
    data += "EOD\n";
    if (!any || nv == 0) {
      NoData(s, "no finite values");
      continue;
    }
    s += data + xr + XTics(summary.variants) + "set boxwidth 0.5\nset style fill solid 0.3\n";
    const std::string d = "$box" + std::to_string(m);
    s += "plot " + d + " using 1:2:3:4:5 with candlesticks lc rgb '#1f77b4' lw 1.5 whiskerbars, " + d +
         " using 1:6:6:6:6 with candlesticks lc rgb 'black' lw 2\n";
  }

  // Success rate with the Wilson interval.
  s += "reset\nset output " + GpQuote(files[std::size(kMetrics)].string()) + "\nset title " +
       GpQuote(summary.scenario + ": success rate per variant (95% Wilson interval)") +
       "\nset ylabel 'success rate'\nset grid ytics\nset key off\n";
  if (nv == 0) {
    NoData(s, "no variants");
  } else {
    s += "$rate << EOD\n";
    for (std::size_t v = 0; v < summary.per_variant.size(); ++v) {
      const VariantSummary& vs = summary.per_variant[v];
      s += std::to_string(v + 1) + ' ';
      GpNum(s, vs.success_rate);
      s += ' ';
      GpNum(s, vs.success_ci_low);
      s += ' ';
      GpNum(s, vs.success_ci_high);
      s += '\n';
    }
    s += "EOD\n" + xr + XTics(summary.variants) +
         "set yrange [0:1.05]\nset boxwidth 0.5\nset style fill solid 0.4\n"
         "plot $rate using 1:2 with boxes lc rgb '#2ca02c', $rate using 1:2:3:4 with yerrorbars lc rgb 'black' pt 7 lw 1.5\n";
  }

  s += "set output\n";
  return s;
}

}  // namespace

Status WriteMonteCarloPlots(const MonteCarloSummary& summary,
                                                const std::vector<TrialOutcome>& outcomes, const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    return Error("plots: cannot create directory '" + dir.string() + "'" + (ec ? ": " + ec.message() : std::string()));
  }
  const std::string stem = ".servobench_mc_plots_" + std::to_string(::getpid());
  const fs::path script_file = dir / (stem + ".gp");
  std::vector<fs::path> files = PlotFiles(dir);
  {
    const internal::PlotPart sensitivity = internal::SensitivityPlots(summary, outcomes, dir);
    const std::string script = PlotScript(summary, outcomes, files) + sensitivity.script + "set output\n";
    files.insert(files.end(), sensitivity.files.begin(), sensitivity.files.end());
    std::FILE* f = std::fopen(script_file.c_str(), "wb");
    if (f == nullptr) return Error("plots: cannot write to directory '" + dir.string() + "'");
    const bool ok = std::fwrite(script.data(), 1, script.size(), f) == script.size();
    if (std::fclose(f) != 0 || !ok) {
      fs::remove(script_file, ec);
      return Error("plots: cannot write '" + script_file.string() + "'");
    }
  }
  if (Status e = internal::RunGnuplotScript(script_file); !e) return e;
  for (const fs::path& p : files) {
    if (!fs::exists(p, ec) || fs::file_size(p, ec) == 0) return Error("plots: gnuplot did not write '" + p.string() + "'");
  }
  return {};
}

}  // namespace servobench::server
