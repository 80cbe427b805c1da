// Sensitivity plots (mc_sensitivity_plots.h): per metric, the indices of
// every field with their intervals, one panel per variant side by side;
// and per metric a grid of scatter plots, one row per variant, one panel
// per top field, successes and failures apart.
#include "mc_sensitivity_plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "gnuplot.h"

namespace servobench::server::internal {
namespace {

namespace fs = std::filesystem;

constexpr std::size_t kTopFields = 3;
constexpr int kScatterColumns = 3;  // per trial in the data blocks: success, then the three metrics below

struct ScatterMetric {
  const char* name;
  const char* label;
  int column;  // in the trials data block
};
constexpr ScatterMetric kScatter[] = {
    {"steady_state_px", "steady-state error (px)", 2},
    {"settle_time_s", "settle time (s)", 3},
    {"max_tilt_deg", "max tilt (deg)", 4},
};

std::string Terminal(int width, int height) {
  return "set terminal pngcairo size " + std::to_string(width) + "," + std::to_string(height) +
         " noenhanced font 'sans,9'\n";
}

// Left and right edges (screen fractions) of panel c of `columns`, with room for labels left of the first.
std::string PanelMargins(int c, int columns, double label_room) {
  const double width = (1.0 - label_room - 0.02) / columns;
  const double left = label_room + c * width;
  std::string s = "set lmargin at screen ";
  GpNum(s, left + (c == 0 ? 0.0 : 0.01));
  s += "\nset rmargin at screen ";
  GpNum(s, left + width - 0.01);
  return s + "\n";
}

const MetricSensitivity* Find(const VariantSummary& v, const std::string& metric) {
  for (const MetricSensitivity& m : v.sensitivity)
    if (m.metric == metric) return &m;
  return nullptr;
}

// One bar chart: per variant a panel, per field (draw order) a bar of the
// ranking index with its interval; the first order as a dot for sobol_saltelli.
std::string BarChart(const MonteCarloSummary& s, const std::string& metric, const fs::path& file) {
  const std::size_t k = s.parameters.size();
  const int nv = static_cast<int>(s.per_variant.size());
  const bool sobol = s.design == "sobol_saltelli";
  std::string out = "reset\n" + Terminal(320 + 260 * std::max(nv, 1), 140 + 24 * static_cast<int>(std::max<std::size_t>(k, 1))) +
                    "set output " + GpQuote(file.string()) + "\n";
  if (k == 0 || nv == 0) {
    NoData(out, "no sampled fields");
    return out;
  }
  out += "set multiplot layout 1," + std::to_string(nv) + " title " +
         GpQuote(s.scenario + ": " + metric + (sobol ? ", total Sobol' index (bar, 95% CI) and first order (dot)"
                                                    : ", correlation ratio = first-order share of variance (95% CI)")) +
         "\nset xrange [-0.1:1.1]\nset yrange [" + std::to_string(k) + ".6:0.4]\nset grid xtics\nset key off\n"
         "set style fill solid 0.5\nset xlabel 'share of variance'\n";
  for (int v = 0; v < nv; ++v) {
    const VariantSummary& vs = s.per_variant[static_cast<std::size_t>(v)];
    const MetricSensitivity* m = Find(vs, metric);
    out += PanelMargins(v, nv, 0.22);
    out += "set ytics (";
    for (std::size_t i = 0; i < k; ++i) {
      out += (i ? ", " : "") + GpQuote(v == 0 ? ShortParameterName(s.parameters[i], s.parameters) : std::string()) +
             " " + std::to_string(i + 1);
    }
    out += ")\nset title " + GpQuote(vs.name) + "\n";
    if (m == nullptr || !m->skipped.empty()) {
      out += "set label 99 " + GpQuote(m == nullptr ? std::string("no analysis") : m->finding.substr(metric.size() + 2)) +
             " at graph 0.5, graph 0.5 center\nplot NaN notitle\nunset label 99\n";
      continue;
    }
    const std::string d = "$bars_" + metric + "_" + std::to_string(v);
    out += d + " << EOD\n";
    for (std::size_t i = 0; i < k; ++i) {
      const auto it = std::find_if(m->ranking.begin(), m->ranking.end(),
                                   [&](const ParameterSensitivity& p) { return p.parameter == s.parameters[i]; });
      out += std::to_string(i + 1);
      for (double x : {it == m->ranking.end() ? NAN : (sobol ? it->total.value : it->first_order.value),
                       it == m->ranking.end() ? NAN : (sobol ? it->total.low : it->first_order.low),
                       it == m->ranking.end() ? NAN : (sobol ? it->total.high : it->first_order.high),
                       it == m->ranking.end() ? NAN : it->first_order.value}) {
        out += ' ';
        GpNum(out, x);
      }
      out += '\n';
    }
    out += "EOD\nplot " + d + " using (0.5*$2):1:(0):2:($1-0.35):($1+0.35) with boxxyerror lc rgb '#1f77b4', " + d +
           " using 2:1:3:4 with xerrorbars pt 0 lc rgb 'black'";
    if (sobol) out += ", " + d + " using 5:1 with points pt 7 ps 0.8 lc rgb '#d62728'";
    out += "\n";
  }
  return out + "unset multiplot\n";
}

// Per variant a data block: success, steady, settle, tilt, then the fields in draw order.
std::string TrialBlocks(const MonteCarloSummary& s, const std::vector<TrialOutcome>& outcomes) {
  std::string out;
  for (std::size_t v = 0; v < s.per_variant.size(); ++v) {
    out += "$trials_" + std::to_string(v) + " << EOD\n";
    for (const TrialOutcome& o : outcomes) {
      if (o.variant != static_cast<int>(v)) continue;
      out += o.success ? "1" : "0";
      for (double x : {o.steady_state_px, o.settle_time_s, o.max_tilt_deg}) {
        out += ' ';
        GpNum(out, x);
      }
      for (const std::string& p : s.parameters) {
        const auto it = std::find_if(o.sampled.begin(), o.sampled.end(), [&](const auto& kv) { return kv.first == p; });
        out += ' ';
        GpNum(out, it == o.sampled.end() ? NAN : it->second);
      }
      out += '\n';
    }
    out += "EOD\n";
  }
  return out;
}

// The top fields of a variant's metric (ranking order; draw order when there is no ranking).
std::vector<std::size_t> TopFields(const MonteCarloSummary& s, const MetricSensitivity* m) {
  std::vector<std::size_t> top;
  if (m != nullptr) {
    for (const ParameterSensitivity& p : m->ranking) {
      const auto it = std::find(s.parameters.begin(), s.parameters.end(), p.parameter);
      if (it != s.parameters.end() && top.size() < kTopFields) top.push_back(static_cast<std::size_t>(it - s.parameters.begin()));
    }
  }
  for (std::size_t i = 0; top.size() < std::min(kTopFields, s.parameters.size()); ++i)
    if (std::find(top.begin(), top.end(), i) == top.end()) top.push_back(i);
  return top;
}

std::string IndexNote(const MonteCarloSummary& s, const MetricSensitivity* m, const std::string& path) {
  if (m == nullptr) return "";
  for (const ParameterSensitivity& p : m->ranking) {
    if (p.parameter != path) continue;
    std::string note;
    char buf[48];
    std::snprintf(buf, sizeof buf, " (%s %.2f)", s.design == "sobol_saltelli" ? "total" : "share",
                  s.design == "sobol_saltelli" ? p.total.value : p.first_order.value);
    return buf;
  }
  return "";
}

// Whether variant v has a trial with a finite metric and field value (gnuplot stops on a panel without a point).
bool AnyPoint(const std::vector<TrialOutcome>& outcomes, int v, const ScatterMetric& metric, const std::string& path) {
  for (const TrialOutcome& o : outcomes) {
    if (o.variant != v) continue;
    const double y = metric.column == 2 ? o.steady_state_px : metric.column == 3 ? o.settle_time_s : o.max_tilt_deg;
    for (const auto& [p, x] : o.sampled)
      if (p == path && std::isfinite(x) && std::isfinite(y)) return true;
  }
  return false;
}

std::string ScatterGrid(const MonteCarloSummary& s, const std::vector<TrialOutcome>& outcomes,
                        const ScatterMetric& metric, const fs::path& file) {
  const int nv = static_cast<int>(s.per_variant.size());
  const int columns = static_cast<int>(std::min(kTopFields, s.parameters.size()));
  std::string out = "reset\n" + Terminal(120 + 380 * std::max(columns, 1), 60 + 250 * std::max(nv, 1)) +
                    "set output " + GpQuote(file.string()) + "\n";
  if (nv == 0 || columns == 0) {
    NoData(out, "no sampled fields");
    return out;
  }
  out += "set multiplot layout " + std::to_string(nv) + "," + std::to_string(columns) + " title " +
         GpQuote(s.scenario + ": " + metric.label + " against the top fields of each variant (green: success, red: failure)") +
         "\nset grid\nset key off\nset xtics rotate by 30 right\nset ylabel " + GpQuote(metric.label) + "\n";
  for (int v = 0; v < nv; ++v) {
    const MetricSensitivity* m = Find(s.per_variant[static_cast<std::size_t>(v)], metric.name);
    const std::vector<std::size_t> top = TopFields(s, m);
    for (int c = 0; c < columns; ++c) {
      const std::size_t field = top[static_cast<std::size_t>(c)];
      const std::string& path = s.parameters[field];
      out += "set title " + GpQuote(s.per_variant[static_cast<std::size_t>(v)].name + ": " +
                                    ShortParameterName(path, s.parameters) + IndexNote(s, m, path)) + "\n";
      out += "set autoscale\n";
      if (!AnyPoint(outcomes, v, metric, path)) {
        NoData(out, "no trial with a finite value");
        continue;
      }
      const std::string d = "$trials_" + std::to_string(v);
      const std::string x = "(column(" + std::to_string(kScatterColumns + 2 + static_cast<int>(field)) + "))";
      const std::string y = std::to_string(metric.column);
      out += "plot " + d + " using " + x + ":($1 == 1 ? column(" + y + ") : NaN) with points pt 6 ps 0.6 lc rgb '#2ca02c', " +
             d + " using " + x + ":($1 == 0 ? column(" + y + ") : NaN) with points pt 2 ps 0.6 lc rgb '#d62728'";
      // The threshold as a plotted line (an arrow outside a panel's range would be drawn in the next panel).
      if (std::string(metric.name) == "steady_state_px" && std::isfinite(s.success_px)) {
        out += ", ";
        GpNum(out, s.success_px);
        out += " with lines dt 2 lw 1.5 lc rgb 'black'";
      }
      out += "\n";
    }
  }
  return out + "unset multiplot\n";
}

}  // namespace

PlotPart SensitivityPlots(const MonteCarloSummary& summary, const std::vector<TrialOutcome>& outcomes, const fs::path& dir) {
  PlotPart part;
  part.script = TrialBlocks(summary, outcomes);
  for (const char* metric : {"steady_state_px", "settle_time_s", "max_tilt_deg", "success"}) {
    part.files.push_back(dir / (std::string("mc_sensitivity_") + metric + ".png"));
    part.script += BarChart(summary, metric, part.files.back());
  }
  for (const ScatterMetric& metric : kScatter) {
    part.files.push_back(dir / (std::string("mc_scatter_") + metric.name + ".png"));
    part.script += ScatterGrid(summary, outcomes, metric, part.files.back());
  }
  return part;
}

}  // namespace servobench::server::internal
