// The CSV files of a Monte Carlo run: one row per trial, one row per
// sensitivity index (report/mc_outputs.h).

#include "servobench/server/report/mc_outputs.h"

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

namespace fs = std::filesystem;
constexpr double kNaN = TrialOutcome::kNaN;

bool ByVariantTrial(const TrialOutcome& x, const TrialOutcome& y) {
  return std::tie(x.variant, x.trial, x.seed) < std::tie(y.variant, y.trial, y.seed);
}

// Shortest round-trip form; NaN as "nan".
void CsvNum(std::string& out, double x) {
  if (std::isnan(x)) {
    out += "nan";
    return;
  }
  char tmp[32];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, x);
  out.append(tmp, r.ptr);
}

void CsvField(std::string& out, const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) {
    out += s;
    return;
  }
  out += '"';
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
}

// Creates the parent directory, writes the text.
Status WriteCsvFile(const std::string& text, const fs::path& file) {
  std::error_code ec;
  if (file.has_parent_path()) {
    fs::create_directories(file.parent_path(), ec);
    if (ec) return Error("csv: cannot create directory '" + file.parent_path().string() + "': " + ec.message());
  }
  std::FILE* f = std::fopen(file.c_str(), "wb");
  if (f == nullptr) return Error("csv: cannot write '" + file.string() + "': " + std::strerror(errno));
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  if (std::fclose(f) != 0 || !ok) return Error("csv: cannot write '" + file.string() + "'");
  return {};
}

}  // namespace

Status WriteTrialsCsv(const std::vector<TrialOutcome>& outcomes,
                                          const std::vector<std::string>& variant_names, const fs::path& file) {
  std::vector<const TrialOutcome*> rows;
  rows.reserve(outcomes.size());
  for (const TrialOutcome& o : outcomes) rows.push_back(&o);
  std::sort(rows.begin(), rows.end(), [](const TrialOutcome* x, const TrialOutcome* y) { return ByVariantTrial(*x, *y); });
  std::vector<std::string> columns;
  std::map<std::string, std::size_t> column_of;
  for (const TrialOutcome* o : rows) {
    for (const auto& kv : o->sampled) {
      if (column_of.emplace(kv.first, columns.size()).second) columns.push_back(kv.first);
    }
  }
  std::string text =
      "variant,trial,seed,success,status,settle_time_s,steady_state_px,max_tilt_deg,solve_p50_us,solve_p99_us,"
      "solve_max_us,infeasible,fallbacks,features_lost_steps";
  for (const std::string& c : columns) {
    text += ',';
    CsvField(text, c);
  }
  text += ",reason\n";
  std::vector<double> values(columns.size());
  for (const TrialOutcome* o : rows) {
    const std::string name = (o->variant >= 0 && static_cast<std::size_t>(o->variant) < variant_names.size())
                                 ? variant_names[static_cast<std::size_t>(o->variant)]
                                 : std::to_string(o->variant);
    CsvField(text, name);
    text += ',' + std::to_string(o->trial) + ',' + std::to_string(o->seed) + ',' + (o->success ? "1" : "0") + ',';
    CsvField(text, o->status);
    for (double x : {o->settle_time_s, o->steady_state_px, o->max_tilt_deg, o->solve_p50_us, o->solve_p99_us,
                     o->solve_max_us}) {
      text += ',';
      CsvNum(text, x);
    }
    text += ',' + std::to_string(o->infeasible) + ',' + std::to_string(o->fallbacks) + ',' +
            std::to_string(o->features_lost_steps);
    std::fill(values.begin(), values.end(), kNaN);
    for (const auto& [path, x] : o->sampled) values[column_of[path]] = x;
    for (double x : values) {
      text += ',';
      CsvNum(text, x);
    }
    text += ',';
    CsvField(text, o->reason);
    text += '\n';
  }
  return WriteCsvFile(text, file);
}

Status WriteSensitivityCsv(const MonteCarloSummary& summary, const fs::path& file) {
  std::string text =
      "variant,metric,method,samples,left_out,explained,explained_low,explained_high,rank,parameter,first_order,"
      "first_order_low,first_order_high,total,total_low,total_high,p_value,p_family,shape,finding\n";
  for (const VariantSummary& v : summary.per_variant) {
    for (const MetricSensitivity& m : v.sensitivity) {
      // One row per field; a metric without indices gets one row with the fields empty.
      const std::size_t rows = std::max<std::size_t>(m.ranking.size(), 1);
      for (std::size_t r = 0; r < rows; ++r) {
        CsvField(text, v.name);
        text += ',' + m.metric + ',' + m.method + ',' + std::to_string(m.samples) + ',' + std::to_string(m.left_out);
        for (double x : {m.explained.value, m.explained.low, m.explained.high}) {
          text += ',';
          CsvNum(text, x);
        }
        if (r < m.ranking.size()) {
          const ParameterSensitivity& p = m.ranking[r];
          text += ',' + std::to_string(r + 1) + ',';
          CsvField(text, p.parameter);
          for (double x : {p.first_order.value, p.first_order.low, p.first_order.high, p.total.value, p.total.low,
                           p.total.high, p.p_value, p.p_family}) {
            text += ',';
            CsvNum(text, x);
          }
          text += std::string(",") + EffectShapeName(p.shape) + ',';
        } else {
          text += ",,,nan,nan,nan,nan,nan,nan,nan,nan,,";
        }
        CsvField(text, m.finding);
        text += '\n';
      }
    }
  }
  return WriteCsvFile(text, file);
}

}  // namespace servobench::server
