// The readable tables the CLI prints: a run's metrics (FormatTable) and a
// Monte Carlo summary (FormatSummary).
#include "servobench/server/report/tables.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

namespace servobench::server {
namespace {

std::string FormatNum(double x, int digits = 4) {
  if (!std::isfinite(x)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  return buf;
}

std::string Interval(const IndexEstimate& e) {
  return FormatNum(e.value, 2) + " [" + FormatNum(e.low, 2) + ", " + FormatNum(e.high, 2) + "]";
}

// A variant's sensitivity: per metric the finding, then its top fields.
void FormatSensitivity(std::ostringstream& out, const VariantSummary& v, const std::vector<std::string>& parameters) {
  constexpr std::size_t kTop = 3;
  if (v.sensitivity.empty()) return;
  const bool sobol = v.sensitivity.front().method == "sobol_saltelli";
  out << "    sensitivity ("
      << (sobol ? "Sobol' indices: total [95% CI], first order [95% CI]"
                : "correlation ratio: share of variance [95% CI], permutation p alone and family-wise over the fields")
      << "; top " << kTop << " per metric):\n";
  for (const MetricSensitivity& m : v.sensitivity) {
    out << "      " << m.finding << "\n";
    if (!m.skipped.empty()) continue;
    out << "        " << m.samples << (sobol ? " base samples" : " trials");
    if (m.left_out > 0) out << " (" << m.left_out << " left out: non-finite" << (sobol ? " or incomplete" : "") << ")";
    out << ", single fields explain " << Interval(m.explained) << "\n";
    for (std::size_t i = 0; i < std::min(kTop, m.ranking.size()); ++i) {
      const ParameterSensitivity& p = m.ranking[i];
      char name[64];
      std::snprintf(name, sizeof name, "%-36s", ShortParameterName(p.parameter, parameters).c_str());
      out << "        " << name << " ";
      if (sobol) {
        out << "total " << Interval(p.total) << "  first " << Interval(p.first_order);
      } else {
        out << Interval(p.first_order) << "  p " << FormatNum(p.p_value, 2) << ", family-wise " << FormatNum(p.p_family, 2);
      }
      out << "  " << EffectShapeName(p.shape) << "\n";
    }
  }
}

}  // namespace

std::string FormatTable(const RunMetrics& metrics) {
  using Row = std::vector<std::string>;
  const Row header = {"vehicle", "controller", "segment", "status", "settle_s", "steady_px",
                      "rms_px", "max_tilt_deg", "lost", "solve_p50_us", "solve_p99_us", "reason"};
  // Columns 4..10 are numbers: right-aligned. The reason (last) is not padded.
  auto is_numeric = [](std::size_t c) { return c >= 4 && c <= 10; };
  auto num = [](double x, int decimals) { return std::isfinite(x) ? FixedNumber(x, decimals) : std::string("-"); };
  auto sig = [](double x) { return std::isfinite(x) ? CompactNumber(x) : std::string("-"); };

  std::vector<Row> rows;
  rows.push_back(header);
  for (const VehicleMetrics& v : metrics.vehicles) {
    const bool has_solver = v.solver.count > 0;
    rows.push_back(Row{v.name, v.controller, "(all)", v.status, "-", "-", "-", num(v.max_tilt_deg, 2),
                       std::to_string(v.features_lost_steps),
                       has_solver ? num(v.solver.solve_us.p50, 1) : "-",
                       has_solver ? num(v.solver.solve_us.p99, 1) : "-", v.reason});
    for (const SegmentMetrics& s : v.segments) {
      rows.push_back(Row{"", "", s.name, s.status, s.settle_time_s ? num(*s.settle_time_s, 2) : "never",
                         sig(s.steady_state_px), sig(s.feature_rms_px), num(s.max_tilt_deg, 2),
                         std::to_string(s.features_lost_steps), "", "", s.reason});
    }
  }
  std::vector<std::size_t> width(header.size(), 0);
  for (const Row& r : rows) {
    for (std::size_t c = 0; c + 1 < r.size(); ++c) width[c] = std::max(width[c], r[c].size());
  }
  std::string out;
  for (const Row& r : rows) {
    std::string line;
    for (std::size_t c = 0; c < r.size(); ++c) {
      if (c > 0) line += "  ";
      if (c + 1 == r.size()) {
        line += r[c];
      } else if (is_numeric(c)) {
        line.append(width[c] - r[c].size(), ' ');
        line += r[c];
      } else {
        line += r[c];
        line.append(width[c] - r[c].size(), ' ');
      }
    }
    while (!line.empty() && line.back() == ' ') line.pop_back();
    out += line;
    out += '\n';
  }
  out += "run: scenario '" + metrics.scenario + "', seed " + std::to_string(metrics.seed) + ", sim " +
         FixedNumber(metrics.sim_time_s, 2) + " s, wall " + FixedNumber(metrics.wall_time_s, 3) + " s, realtime factor " +
         (std::isfinite(metrics.realtime_factor) ? FixedNumber(metrics.realtime_factor, 1) + "x" : std::string("-")) +
         ", threads " + std::to_string(metrics.threads) + "\n";
  return out;
}

std::string FormatSummary(const MonteCarloSummary& s) {
  std::ostringstream out;
  out << "Monte Carlo: " << s.scenario << ", " << s.trials << " trials x " << s.variants.size() << " variants, design "
      << s.design;
  if (s.base_samples > 0) out << " (" << s.base_samples << " base samples x " << s.parameters.size() + 2 << ")";
  if (s.wall_time_s > 0) out << ", " << FormatNum(s.wall_time_s) << " s wall, " << FormatNum(s.trials_per_second) << " trials/s";
  out << "\n";
  auto q = [&](const char* name, const Quantiles& x) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "    %-16s p5 %-10s p50 %-10s p95 %-10s", name, FormatNum(x.p5).c_str(),
                  FormatNum(x.p50).c_str(), FormatNum(x.p95).c_str());
    out << buf;
    if (x.non_finite > 0) out << " (" << x.non_finite << " none)";
    out << "\n";
  };
  for (const VariantSummary& v : s.per_variant) {
    out << "\n" << v.name << ": success " << v.successes << "/" << v.trials << " = " << FormatNum(100.0 * v.success_rate, 4)
        << "% [95% CI " << FormatNum(100.0 * v.success_ci_low, 4) << ", " << FormatNum(100.0 * v.success_ci_high, 4)
        << "]\n";
    q("settle_time_s", v.settle_time_s);
    q("steady_state_px", v.steady_state_px);
    q("max_tilt_deg", v.max_tilt_deg);
    q("solve_p50_us", v.solve_p50_us);
    q("solve_p99_us", v.solve_p99_us);
    q("solve_max_us", v.solve_max_us);
    out << "    never settled " << v.never_settled << ", infeasible " << v.infeasible << ", fallbacks " << v.fallbacks
        << "\n";
    if (!v.failures_by_status.empty()) {
      out << "    failures:";
      for (const auto& [status, n] : v.failures_by_status) out << " " << status << " " << n;
      out << "\n";
    }
    if (!v.worst.empty()) out << "    worst trials:\n";
    for (const TrialOutcome& o : v.worst) {
      out << "      trial " << o.trial << " seed " << o.seed << " " << o.status << " steady " << FormatNum(o.steady_state_px)
          << " px";
      if (!o.reason.empty()) out << " (" << o.reason << ")";
      if (!o.sampled.empty()) {
        out << "\n        ";
        for (std::size_t i = 0; i < o.sampled.size(); ++i) {
          out << (i ? ", " : "") << o.sampled[i].first << "=" << FormatNum(o.sampled[i].second, 6);
        }
      }
      out << "\n";
    }
    FormatSensitivity(out, v, s.parameters);
  }
  if (!s.comparisons.empty()) out << "\npaired comparisons (same trials):\n";
  for (const PairedComparison& c : s.comparisons) {
    out << "  " << c.b << " vs " << c.a << ": " << c.pairs << " pairs, both " << c.both_success << ", only " << c.a << " "
        << c.only_a << ", only " << c.b << " " << c.only_b << ", neither " << c.neither << "; McNemar p "
        << FormatNum(c.mcnemar_p) << "; median steady diff " << FormatNum(c.median_steady_diff_px) << " px, Wilcoxon p "
        << FormatNum(c.wilcoxon_p) << "\n";
  }
  bool header = false;
  for (const VariantSummary& v : s.per_variant) {
    if (v.sensitivity.empty()) continue;
    if (!header) out << "\nfindings:\n";
    header = true;
    out << "  " << v.name << ": " << v.sensitivity.front().finding << "\n";
  }
  return out.str();
}

}  // namespace servobench::server
