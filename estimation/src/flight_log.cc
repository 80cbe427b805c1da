#include "servobench/estimation/flight_log.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>
#include <unordered_map>

#include "servobench/common/result.h"

namespace servobench::estimation {
namespace {

namespace fs = std::filesystem;

// One column: its name and where its value goes in a sample.
struct Column {
  const char* name;
  double* (*field)(FlightLogSample&);
};

// A group of columns that is present only as a whole.
struct Group {
  const char* label;  // for messages
  std::vector<Column> columns;
  bool required;      // the file must have it
  bool finite;        // every value must be finite (else `nan` marks a missing value)
  bool FlightLogColumns::*flag;  // nullptr for required groups
};

#define SB_FIELD(expr) [](FlightLogSample& s) -> double* { return &(expr); }

const std::vector<Group>& Groups() {
  static const std::vector<Group> groups = {
      {"time", {{"t_s", SB_FIELD(s.t_s)}}, true, true, nullptr},
      {"position",
       {{"p_x_m", SB_FIELD(s.p_W_m.x())}, {"p_y_m", SB_FIELD(s.p_W_m.y())}, {"p_z_m", SB_FIELD(s.p_W_m.z())}},
       false, false, &FlightLogColumns::position},
      {"velocity",
       {{"v_x_mps", SB_FIELD(s.v_W_mps.x())},
        {"v_y_mps", SB_FIELD(s.v_W_mps.y())},
        {"v_z_mps", SB_FIELD(s.v_W_mps.z())}},
       false, false, &FlightLogColumns::velocity},
      {"attitude",
       {{"q_w", SB_FIELD(s.q_WB.w())},
        {"q_x", SB_FIELD(s.q_WB.x())},
        {"q_y", SB_FIELD(s.q_WB.y())},
        {"q_z", SB_FIELD(s.q_WB.z())}},
       true, true, nullptr},
      {"body rates",
       {{"omega_x_radps", SB_FIELD(s.omega_B_radps.x())},
        {"omega_y_radps", SB_FIELD(s.omega_B_radps.y())},
        {"omega_z_radps", SB_FIELD(s.omega_B_radps.z())}},
       true, true, nullptr},
      {"specific force",
       {{"f_x_mps2", SB_FIELD(s.specific_force_B_mps2.x())},
        {"f_y_mps2", SB_FIELD(s.specific_force_B_mps2.y())},
        {"f_z_mps2", SB_FIELD(s.specific_force_B_mps2.z())}},
       true, true, nullptr},
      {"thrust/torque commands",
       {{"thrust_cmd_n", SB_FIELD(s.thrust_cmd_n)},
        {"tau_x_cmd_nm", SB_FIELD(s.tau_cmd_nm.x())},
        {"tau_y_cmd_nm", SB_FIELD(s.tau_cmd_nm.y())},
        {"tau_z_cmd_nm", SB_FIELD(s.tau_cmd_nm.z())}},
       false, true, &FlightLogColumns::wrench_cmd},
      {"rotor commands",
       {{"rotor0_cmd_n", SB_FIELD(s.rotor_cmd_n[0])},
        {"rotor1_cmd_n", SB_FIELD(s.rotor_cmd_n[1])},
        {"rotor2_cmd_n", SB_FIELD(s.rotor_cmd_n[2])},
        {"rotor3_cmd_n", SB_FIELD(s.rotor_cmd_n[3])}},
       false, true, &FlightLogColumns::rotor_cmd},
      {"motor commands",
       {{"motor0_u", SB_FIELD(s.motor_u[0])},
        {"motor1_u", SB_FIELD(s.motor_u[1])},
        {"motor2_u", SB_FIELD(s.motor_u[2])},
        {"motor3_u", SB_FIELD(s.motor_u[3])}},
       false, true, &FlightLogColumns::motor_u},
      {"rotor thrusts",
       {{"rotor0_thrust_n", SB_FIELD(s.rotor_thrust_n[0])},
        {"rotor1_thrust_n", SB_FIELD(s.rotor_thrust_n[1])},
        {"rotor2_thrust_n", SB_FIELD(s.rotor_thrust_n[2])},
        {"rotor3_thrust_n", SB_FIELD(s.rotor_thrust_n[3])}},
       false, false, &FlightLogColumns::rotor_thrust},
      {"ground contact", {{"on_ground", SB_FIELD(s.on_ground)}}, false, false, &FlightLogColumns::on_ground},
  };
  return groups;
}

#undef SB_FIELD

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// Splits on ',' into `fields` (views into `line`).
void SplitFields(std::string_view line, std::vector<std::string_view>& fields) {
  fields.clear();
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      fields.push_back(Trim(line.substr(start)));
      return;
    }
    fields.push_back(Trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

// For messages: a cell shown as given, shortened when long.
std::string Shown(std::string_view cell) {
  std::string s(1, '\'');
  s.append(cell.substr(0, 40));
  if (cell.size() > 40) s.append("...");
  s.push_back('\'');
  return s;
}

bool ParseDouble(std::string_view cell, double& out) {
  if (cell.empty()) return false;
  const char* first = cell.data();
  const char* last = cell.data() + cell.size();
  if (*first == '+') ++first;  // from_chars does not take a leading '+'
  const auto r = std::from_chars(first, last, out);
  if (r.ec == std::errc::result_out_of_range) {
    // Overflow or underflow: strtod's answer (+-inf or a denormal/0) on a bounded copy.
    const std::string copy(first, last);
    char* end = nullptr;
    out = std::strtod(copy.c_str(), &end);
    return end == copy.c_str() + copy.size();
  }
  return r.ec == std::errc() && r.ptr == last;
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) {
    if (!s.empty()) s += ", ";
    s += n;
  }
  return s;
}

class Writer {
 public:
  explicit Writer(std::string& out) : out_(out) {}
  void Text(std::string_view s) { out_.append(s); }
  void Num(double x) {
    char tmp[32];
    const auto r = std::to_chars(tmp, tmp + sizeof tmp, x);
    out_.append(tmp, r.ptr);
  }

 private:
  std::string& out_;
};

// The groups the writer writes, in file order.
std::vector<const Group*> WrittenGroups(const FlightLogColumns& c) {
  std::vector<const Group*> out;
  for (const Group& g : Groups()) {
    if (g.required || c.*(g.flag)) out.push_back(&g);
  }
  return out;
}

void AppendHeader(const std::vector<const Group*>& groups, std::string& out) {
  bool first = true;
  for (const Group* g : groups) {
    for (const Column& c : g->columns) {
      if (!first) out.push_back(',');
      out.append(c.name);
      first = false;
    }
  }
  out.push_back('\n');
}

void AppendRow(const std::vector<const Group*>& groups, const FlightLogSample& sample, std::string& out) {
  FlightLogSample s = sample;  // the accessors take a mutable sample
  Writer w(out);
  bool first = true;
  for (const Group* g : groups) {
    for (const Column& c : g->columns) {
      if (!first) w.Text(",");
      w.Num(*c.field(s));
      first = false;
    }
  }
  out.push_back('\n');
}

// The lines of a text, '\r\n' or '\n' terminated, with their 1-based numbers.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  bool Next(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    line = text_.substr(pos_, end - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = end + 1;
    ++line_no_;
    return true;
  }
  [[nodiscard]] std::size_t line_no() const { return line_no_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t line_no_ = 0;
};

using ColumnIndex = std::unordered_map<std::string_view, std::size_t>;

// Header name -> field index; a name given twice is an error.
Result<ColumnIndex> IndexHeader(const std::vector<std::string_view>& fields, std::size_t header_line) {
  ColumnIndex index;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    if (fields[i].empty()) continue;
    if (!index.emplace(fields[i], i).second) {
      return Error("line " + std::to_string(header_line) + ": column " + std::string(fields[i]) +
                   " appears twice in the header");
    }
  }
  return index;
}

// A group present in the header, and the field of each of its columns.
struct Bound {
  const Group* group;
  std::vector<std::size_t> cells;  // one per column
};

// The complete groups (their flags set in `columns`); an error for a missing
// required column, an incomplete optional group or no actuator signal.
Result<std::vector<Bound>> BindGroups(const ColumnIndex& index, const std::vector<std::string_view>& fields,
                                      FlightLogColumns& columns) {
  std::vector<Bound> bound;
  std::vector<std::string> missing_required;
  std::string incomplete;  // the first group with some but not all columns
  for (const Group& g : Groups()) {
    std::vector<std::size_t> cells;
    std::vector<std::string> absent;
    for (const Column& c : g.columns) {
      const auto it = index.find(c.name);
      if (it == index.end()) {
        absent.emplace_back(c.name);
      } else {
        cells.push_back(it->second);
      }
    }
    if (absent.empty()) {
      bound.push_back({&g, std::move(cells)});
      if (g.flag != nullptr) columns.*(g.flag) = true;
    } else if (g.required) {
      missing_required.insert(missing_required.end(), absent.begin(), absent.end());
    } else if (!cells.empty() && incomplete.empty()) {
      incomplete = "incomplete " + std::string(g.label) + " columns: has " + std::string(fields[cells.front()]) +
                   " but misses " + JoinNames(absent);
    }
  }
  if (!missing_required.empty()) {
    return Error("missing required columns: " + JoinNames(missing_required) +
                 " (a flight log needs t_s, q_w, q_x, q_y, q_z, omega_{x,y,z}_radps, f_{x,y,z}_mps2)");
  }
  if (!incomplete.empty()) return Error(incomplete);
  if (!columns.rotor_cmd && !columns.motor_u && !columns.wrench_cmd) {
    return Error(
        "no actuator columns: need rotor0_cmd_n..rotor3_cmd_n, motor0_u..motor3_u, or thrust_cmd_n with "
        "tau_x_cmd_nm, tau_y_cmd_nm, tau_z_cmd_nm");
  }
  return bound;
}

// One data row (`at`: "line 12"), the quaternion normalised.
Result<FlightLogSample> ParseRow(const std::vector<std::string_view>& fields, const std::vector<Bound>& bound,
                                 const std::string& at) {
  FlightLogSample s;
  for (const Bound& b : bound) {
    for (std::size_t k = 0; k < b.cells.size(); ++k) {
      const Column& c = b.group->columns[k];
      const std::string_view cell = fields[b.cells[k]];
      double value = 0.0;
      if (!ParseDouble(cell, value)) {
        return Error(at + ", column " + c.name + ": not a number, got " + Shown(cell));
      }
      if (b.group->finite && !std::isfinite(value)) {
        return Error(at + ", column " + c.name + ": must be finite, got " + Shown(cell));
      }
      *c.field(s) = value;
    }
  }
  const double qn = s.q_WB.norm();
  if (!(qn > 1e-6)) return Error(at + ": the quaternion q_w, q_x, q_y, q_z has norm " + std::to_string(qn) + ", not a rotation");
  if (std::abs(qn - 1.0) > 1e-12) s.q_WB.coeffs() /= qn;  // a written unit quaternion stays bit-identical
  return s;
}

// The log of a CSV text; errors without the file-name prefix.
Result<FlightLog> ParseLog(std::string_view text) {
  // Header: the first non-empty line.
  LineReader lines(text);
  std::string_view line;
  bool have_header = false;
  while (lines.Next(line)) {
    if (!Trim(line).empty()) {
      have_header = true;
      break;
    }
  }
  if (!have_header) return Error("empty file: no header row (expected a CSV header such as t_s,q_w,...)");

  std::vector<std::string_view> fields;
  SplitFields(line, fields);
  const Result<ColumnIndex> index = IndexHeader(fields, lines.line_no());
  if (!index) return index.error();
  const std::size_t num_fields = fields.size();
  FlightLog log;
  const Result<std::vector<Bound>> bound = BindGroups(*index, fields, log.columns);
  if (!bound) return bound.error();

  // Rows.
  while (lines.Next(line)) {
    if (Trim(line).empty()) continue;
    SplitFields(line, fields);
    const std::string at = "line " + std::to_string(lines.line_no());
    if (fields.size() != num_fields) {
      return Error(at + ": " + std::to_string(fields.size()) + " fields, the header has " +
                   std::to_string(num_fields));
    }
    Result<FlightLogSample> s = ParseRow(fields, *bound, at);
    if (!s) return s.error();
    if (!log.samples.empty() && !(s->t_s > log.samples.back().t_s)) {
      char buf[96];
      std::snprintf(buf, sizeof buf, ", column t_s: time must increase, got %.9g after %.9g", s->t_s,
                    log.samples.back().t_s);
      return Error(at + buf);
    }
    log.samples.push_back(*s);
  }
  if (log.samples.empty()) return Error("no data rows after the header");
  return log;
}

}  // namespace

FlightLogRead ParseFlightLogCsv(std::string_view text, std::string_view name) {
  FlightLogRead result;
  Result<FlightLog> log = ParseLog(text);
  if (!log) {
    result.error = std::string(name) + ": " + log.error().message;
    return result;
  }
  log->source = std::string(name);
  result.log = std::move(*log);
  return result;
}

FlightLogRead ReadFlightLogCsv(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    FlightLogRead r;
    r.error = "cannot read flight log '" + path.string() + "': " + std::strerror(errno);
    return r;
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  FlightLogRead r = ParseFlightLogCsv(buffer.str(), path.string());
  if (r.log) r.log->source = path.string();
  return r;
}

std::string FormatFlightLogCsv(const FlightLog& log) {
  const std::vector<const Group*> groups = WrittenGroups(log.columns);
  std::string out;
  out.reserve(64 + log.samples.size() * 24 * 16);
  AppendHeader(groups, out);
  for (const FlightLogSample& s : log.samples) AppendRow(groups, s, out);
  return out;
}

Status WriteFlightLogCsv(const FlightLog& log, const fs::path& path) {
  std::error_code ec;
  if (path.has_parent_path()) {
    fs::create_directories(path.parent_path(), ec);
    if (ec) return Error("cannot create directory '" + path.parent_path().string() + "': " + ec.message());
  }
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (file == nullptr) return Error("cannot write '" + path.string() + "': " + std::strerror(errno));
  const std::vector<const Group*> groups = WrittenGroups(log.columns);
  std::string buf;
  AppendHeader(groups, buf);
  bool ok = true;
  for (const FlightLogSample& s : log.samples) {
    AppendRow(groups, s, buf);
    if (buf.size() >= (1u << 20)) {
      ok = ok && std::fwrite(buf.data(), 1, buf.size(), file) == buf.size();
      buf.clear();
    }
  }
  ok = ok && std::fwrite(buf.data(), 1, buf.size(), file) == buf.size();
  const int saved_errno = errno;
  const bool closed = std::fclose(file) == 0;
  if (!ok || !closed) return Error("cannot write '" + path.string() + "': " + std::strerror(ok ? errno : saved_errno));
  return {};
}

}  // namespace servobench::estimation
