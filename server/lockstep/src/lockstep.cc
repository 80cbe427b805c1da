#include "servobench/server/lockstep/lockstep.h"

#include <algorithm>
#include <charconv>
#include <concepts>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include <nlohmann/json.hpp>

namespace servobench::server::lockstep {
namespace {

using nlohmann::json;
namespace ctl = servobench::controllers;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string JsonText(const json& value) { return value.dump(-1, ' ', false, json::error_handler_t::replace); }

void AppendVector(std::string& out, const double* values, int n) {
  out += '[';
  for (int i = 0; i < n; ++i) {
    if (i > 0) out += ',';
    AppendNumber(out, values[i]);
  }
  out += ']';
}
void AppendInt(std::string& out, std::int64_t x) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  out.append(buf, r.ptr);
}

// One JSON value of the wire, appended to `out` (numbers as AppendNumber).
void Put(std::string& out, double x) { AppendNumber(out, x); }
void Put(std::string& out, bool b) { out += b ? "true" : "false"; }
void Put(std::string& out, std::integral auto x) { AppendInt(out, static_cast<std::int64_t>(x)); }
void Put(std::string& out, const Eigen::Vector2d& v) { AppendVector(out, v.data(), 2); }
void Put(std::string& out, const Eigen::Vector3d& v) { AppendVector(out, v.data(), 3); }
void Put(std::string& out, const Eigen::Vector4d& v) { AppendVector(out, v.data(), 4); }
void Put(std::string& out, const Eigen::Matrix3d& m) {  // row by row
  out += '[';
  for (int r = 0; r < 3; ++r) {
    if (r > 0) out += ',';
    const Eigen::Vector3d row = m.row(r).transpose();
    Put(out, row);
  }
  out += ']';
}

// Appends one JSON object to `out`, a field at a time: {"key":value,...}.
// The closing brace is written when the writer goes out of scope.
class ObjectWriter {
 public:
  explicit ObjectWriter(std::string& out) : out_(out) { out_ += '{'; }
  ~ObjectWriter() { out_ += '}'; }
  ObjectWriter(const ObjectWriter&) = delete;
  ObjectWriter& operator=(const ObjectWriter&) = delete;

  template <typename T>
  ObjectWriter& Field(const char* key, const T& value) {
    Put(Key(key), value);
    return *this;
  }
  // The field's key; the caller appends its value to the returned string.
  std::string& Key(const char* key) {
    out_ += first_ ? "\"" : ",\"";
    first_ = false;
    out_ += key;
    out_ += "\":";
    return out_;
  }

 private:
  std::string& out_;
  bool first_ = true;
};

void AppendGoal(std::string& out, std::span<const ctl::FeatureGoal> goal) {
  out += '[';
  for (std::size_t i = 0; i < goal.size(); ++i) {
    if (i > 0) out += ',';
    ObjectWriter(out).Field("normalized", goal[i].s).Field("depth_m", goal[i].depth_m);
  }
  out += ']';
}

void AppendSetup(std::string& out, const ctl::ControllerSetup& s) {
  ObjectWriter w(out);
  w.Field("mass_kg", s.believed.mass_kg)
      .Field("inertia_kgm2", s.believed.inertia_kgm2)
      .Field("gravity_mps2", s.believed.gravity_mps2)
      .Field("R_BC", s.mount.R_BC)
      .Field("p_BC_m", s.mount.p_BC_m);
  ObjectWriter(w.Key("intrinsics"))
      .Field("fx_px", s.intrinsics.fx_px)
      .Field("fy_px", s.intrinsics.fy_px)
      .Field("cx_px", s.intrinsics.cx_px)
      .Field("cy_px", s.intrinsics.cy_px)
      .Field("width_px", s.intrinsics.width_px)
      .Field("height_px", s.intrinsics.height_px);
  w.Field("control_period_s", s.control_period_s).Field("num_points", s.num_points);
  AppendGoal(w.Key("goal"), s.goal);
  w.Field("goal_yaw_rad", s.goal_yaw_rad);
}

void AppendObservation(std::string& out, int index, const ctl::Observation& o) {
  ObjectWriter w(out);
  w.Field("index", index);
  std::string& features = w.Key("features");
  features += '[';
  for (std::size_t i = 0; i < o.features.size(); ++i) {
    const ctl::FeatureSample& f = o.features[i];
    if (i > 0) features += ',';
    ObjectWriter(features)
        .Field("pixel_px", f.pixel_px)
        .Field("normalized", f.normalized)
        .Field("depth_m", f.depth_m)
        .Field("valid", f.valid);
  }
  features += ']';
  AppendGoal(w.Key("desired"), o.desired);
  const Eigen::Vector4d q(o.q_WB.w(), o.q_WB.x(), o.q_WB.y(), o.q_WB.z());
  w.Field("segment", o.segment)
      .Field("goal_changed", o.goal_changed)
      .Field("goal_yaw_rad", o.goal_yaw_rad)
      .Field("p_W_m", o.p_W_m)
      .Field("v_W_mps", o.v_W_mps)
      .Field("q_WB", q)
      .Field("rpy_rad", o.rpy_rad)
      .Field("omega_B_radps", o.omega_B_radps)
      .Field("specific_force_B_mps2", o.specific_force_B_mps2)
      .Field("last_command", o.last_command.value);
}

// ---------------------------------------------------------------- reading

struct ReadFailure {
  std::string message;
};
[[noreturn]] void Fail(const std::string& path, const std::string& reason) { throw ReadFailure{path + ": " + reason}; }

std::string Describe(const json& v) {
  if (v.is_object()) return "an object";
  if (v.is_array()) return "an array";
  std::string text = JsonText(v);
  if (text.size() > 64) text = text.substr(0, 64) + "...";
  return text;
}

const json& Field(const json& object, const char* key, const std::string& path) {
  if (!object.is_object()) Fail(path, "expected an object, got " + Describe(object));
  const auto it = object.find(key);
  if (it == object.end()) Fail(path + "." + key, "missing required field");
  return *it;
}

// A number; null is a non-finite value sent as null (read as NaN).
double Number(const json& v, const std::string& path) {
  if (v.is_null()) return kNaN;
  if (!v.is_number()) Fail(path, "expected a number, got " + Describe(v));
  return v.get<double>();
}
double NumberField(const json& o, const char* key, const std::string& path) {
  return Number(Field(o, key, path), path + "." + key);
}
std::int64_t IntegerField(const json& o, const char* key, const std::string& path, std::int64_t lo, std::int64_t hi) {
  const json& v = Field(o, key, path);
  const std::string p = path + "." + key;
  if (!v.is_number_integer()) Fail(p, "expected an integer, got " + Describe(v));
  if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(hi)) {
    Fail(p, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + Describe(v));
  }
  const auto x = v.get<std::int64_t>();
  if (x < lo || x > hi) Fail(p, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + Describe(v));
  return x;
}
bool BoolField(const json& o, const char* key, const std::string& path) {
  const json& v = Field(o, key, path);
  if (!v.is_boolean()) Fail(path + "." + key, "expected true or false, got " + Describe(v));
  return v.get<bool>();
}
const json& ArrayField(const json& o, const char* key, const std::string& path) {
  const json& v = Field(o, key, path);
  if (!v.is_array()) Fail(path + "." + key, "expected an array, got " + Describe(v));
  return v;
}
template <int N>
Eigen::Matrix<double, N, 1> VectorField(const json& o, const char* key, const std::string& path) {
  const json& v = Field(o, key, path);
  const std::string p = path + "." + key;
  if (!v.is_array() || v.size() != static_cast<std::size_t>(N)) {
    Fail(p, "expected an array of " + std::to_string(N) + " numbers, got " +
                (v.is_array() ? std::to_string(v.size()) + " values" : Describe(v)));
  }
  Eigen::Matrix<double, N, 1> out;
  for (int i = 0; i < N; ++i) out(i) = Number(v[static_cast<std::size_t>(i)], p + "[" + std::to_string(i) + "]");
  return out;
}

std::string Index(const std::string& path, std::size_t i) { return path + "[" + std::to_string(i) + "]"; }

void ReadGoal(const json& list, const std::string& path, std::vector<ctl::FeatureGoal>& out) {
  out.resize(list.size());
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string p = Index(path, i);
    out[i].s = VectorField<2>(list[i], "normalized", p);
    out[i].depth_m = NumberField(list[i], "depth_m", p);
  }
}

ctl::ControllerSetup ReadSetup(const json& s, const std::string& path) {
  ctl::ControllerSetup setup;
  setup.believed.mass_kg = NumberField(s, "mass_kg", path);
  setup.believed.inertia_kgm2 = VectorField<3>(s, "inertia_kgm2", path);
  setup.believed.gravity_mps2 = NumberField(s, "gravity_mps2", path);
  const json& rows = Field(s, "R_BC", path);
  if (!rows.is_array() || rows.size() != 3) Fail(path + ".R_BC", "expected 3 rows of 3 numbers, got " + Describe(rows));
  for (int r = 0; r < 3; ++r) {
    const json& row = rows[static_cast<std::size_t>(r)];
    const std::string p = Index(path + ".R_BC", static_cast<std::size_t>(r));
    if (!row.is_array() || row.size() != 3) Fail(p, "expected an array of 3 numbers, got " + Describe(row));
    for (int c = 0; c < 3; ++c) setup.mount.R_BC(r, c) = Number(row[static_cast<std::size_t>(c)], Index(p, static_cast<std::size_t>(c)));
  }
  setup.mount.p_BC_m = VectorField<3>(s, "p_BC_m", path);
  const std::string ip = path + ".intrinsics";
  const json& in = Field(s, "intrinsics", path);
  setup.intrinsics.fx_px = NumberField(in, "fx_px", ip);
  setup.intrinsics.fy_px = NumberField(in, "fy_px", ip);
  setup.intrinsics.cx_px = NumberField(in, "cx_px", ip);
  setup.intrinsics.cy_px = NumberField(in, "cy_px", ip);
  setup.intrinsics.width_px = static_cast<int>(IntegerField(in, "width_px", ip, 1, 1 << 20));
  setup.intrinsics.height_px = static_cast<int>(IntegerField(in, "height_px", ip, 1, 1 << 20));
  setup.control_period_s = NumberField(s, "control_period_s", path);
  setup.num_points = static_cast<int>(IntegerField(s, "num_points", path, 0, 1 << 20));
  ReadGoal(ArrayField(s, "goal", path), path + ".goal", setup.goal);
  setup.goal_yaw_rad = NumberField(s, "goal_yaw_rad", path);
  return setup;
}

// ------------------------------------------------- the fast observe path

// A cursor over one line in exactly the layout of EventWriter::Observe;
// every method returns false (and the line is left to the JSON parser) at
// the first byte that does not fit.
class Cursor {
 public:
  explicit Cursor(std::string_view line) : p_(line.data()), end_(line.data() + line.size()) {}
  bool Lit(std::string_view text) {
    if (static_cast<std::size_t>(end_ - p_) < text.size() || std::memcmp(p_, text.data(), text.size()) != 0) return false;
    p_ += text.size();
    return true;
  }
  bool Peek(char c) const { return p_ < end_ && *p_ == c; }
  bool AtEnd() const { return p_ == end_; }
  // A JSON number (RFC 8259 grammar, checked here: from_chars alone would
  // take "01", "1." or "inf"), or null for a non-finite value.
  bool Number(double& x) {
    if (Lit("null")) {
      x = kNaN;
      return true;
    }
    const char* q = p_;
    if (q < end_ && *q == '-') ++q;
    if (q >= end_) return false;
    if (*q == '0') {
      ++q;
    } else if (*q >= '1' && *q <= '9') {
      while (q < end_ && Digit(*q)) ++q;
    } else {
      return false;
    }
    if (q < end_ && *q == '.') {
      const char* digits = ++q;
      while (q < end_ && Digit(*q)) ++q;
      if (q == digits) return false;
    }
    if (q < end_ && (*q == 'e' || *q == 'E')) {
      ++q;
      if (q < end_ && (*q == '+' || *q == '-')) ++q;
      const char* digits = q;
      while (q < end_ && Digit(*q)) ++q;
      if (q == digits) return false;
    }
    const auto r = std::from_chars(p_, q, x);  // correctly rounded; out of range: the JSON parser says so
    if (r.ec != std::errc() || r.ptr != q) return false;
    // As the JSON parser reads it: an integer token is an integer, so "-0" is +0.0.
    if (x == 0.0 && std::find_if(p_, q, [](char ch) { return ch == '.' || ch == 'e' || ch == 'E'; }) == q) x = 0.0;
    p_ = q;
    return true;
  }
  bool Integer(std::int64_t& x, std::int64_t lo, std::int64_t hi) {
    const char* q = p_;
    if (q < end_ && *q == '-') ++q;
    if (q >= end_ || !Digit(*q) || (*q == '0' && q + 1 < end_ && Digit(q[1]))) return false;
    while (q < end_ && Digit(*q)) ++q;
    if (q < end_ && (*q == '.' || *q == 'e' || *q == 'E')) return false;
    const auto r = std::from_chars(p_, q, x);
    if (r.ec != std::errc() || r.ptr != q || x < lo || x > hi) return false;
    p_ = q;
    return true;
  }
  bool Bool(bool& b) {
    if (Lit("true")) {
      b = true;
      return true;
    }
    b = false;
    return Lit("false");
  }
  // A string (skipped): escapes are stepped over, control bytes refused.
  bool SkipString() {
    if (!Lit("\"")) return false;
    while (p_ < end_) {
      const char c = *p_++;
      if (c == '"') return true;
      if (static_cast<unsigned char>(c) < 0x20) return false;
      if (c == '\\') {
        if (p_ >= end_) return false;
        ++p_;
      }
    }
    return false;
  }
  // A string of printable ASCII without escapes (the fast path's job_id and id).
  bool PlainString(std::string_view& out, std::size_t max_bytes) {
    if (!Lit("\"")) return false;
    const char* start = p_;
    while (p_ < end_ && *p_ != '"') {
      const auto c = static_cast<unsigned char>(*p_);
      if (c < 0x20 || c >= 0x7F || c == '\\') return false;
      ++p_;
    }
    if (p_ >= end_) return false;
    out = std::string_view(start, static_cast<std::size_t>(p_ - start));
    ++p_;
    return out.size() <= max_bytes;
  }
  // The id: a string or an integer.
  bool SkipId() {
    if (Peek('"')) return SkipString();
    std::int64_t ignored = 0;
    return Integer(ignored, std::numeric_limits<std::int64_t>::min(), std::numeric_limits<std::int64_t>::max());
  }
  template <int N>
  bool Vector(Eigen::Matrix<double, N, 1>& v) {
    if (!Lit("[")) return false;
    for (int i = 0; i < N; ++i) {
      if ((i > 0 && !Lit(",")) || !Number(v(i))) return false;
    }
    return Lit("]");
  }
  // "[" item ("," item)* "]" or "[]"; item(i) reads the i-th.
  template <typename F>
  bool List(F&& item) {
    if (!Lit("[")) return false;
    if (Lit("]")) return true;
    for (std::size_t i = 0;; ++i) {
      if (!item(i)) return false;
      if (Lit("]")) return true;
      if (!Lit(",")) return false;
    }
  }

 private:
  static bool Digit(char c) { return c >= '0' && c <= '9'; }
  const char* p_;
  const char* end_;
};

bool ReadGoalFast(Cursor& c, std::vector<ctl::FeatureGoal>& out) {
  std::size_t n = 0;
  const bool ok = c.List([&](std::size_t i) {
    if (out.size() <= i) out.resize(i + 1);
    n = i + 1;
    return c.Lit("{\"normalized\":") && c.Vector<2>(out[i].s) && c.Lit(",\"depth_m\":") && c.Number(out[i].depth_m) &&
           c.Lit("}");
  });
  out.resize(n);
  return ok;
}

}  // namespace

void AppendNumber(std::string& out, double x) {
  if (!std::isfinite(x)) {
    out += "null";
    return;
  }
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);  // shortest round trip
  bool integral_text = true;
  for (const char* c = buf; c < r.ptr; ++c) {
    if (*c == '.' || *c == 'e') {
      integral_text = false;
      break;
    }
  }
  out.append(buf, r.ptr);
  if (integral_text) out += ".0";  // stays a JSON float; keeps the sign of -0.0
}

EventWriter::EventWriter(const json& id, std::string_view job_id) {
  id_and_job_ = ",\"id\":" + JsonText(id) + ",\"job_id\":" + JsonText(json(std::string(job_id)));
}

void EventWriter::ControllerStart(std::string& out, std::int64_t trial, std::optional<int> variant,
                                  std::span<const StartVehicle> vehicles) const {
  out += "{\"type\":\"controller_start\"";
  out += id_and_job_;
  out += ",\"trial\":";
  AppendInt(out, trial);
  if (variant) {
    out += ",\"variant\":";
    AppendInt(out, *variant);
  }
  out += ",\"vehicles\":[";
  for (std::size_t i = 0; i < vehicles.size(); ++i) {
    const StartVehicle& v = vehicles[i];
    if (i > 0) out += ',';
    ObjectWriter w(out);
    w.Field("index", v.index);
    w.Key("name") += JsonText(json(std::string(v.name)));
    w.Key("command") += JsonText(json(std::string(ctl::ToString(v.level))));
    AppendSetup(w.Key("setup"), *v.setup);
  }
  out += "]}\n";
}

void EventWriter::Observe(std::string& out, std::int64_t trial, std::int64_t tick, double time_s,
                          std::span<const int> indices, std::span<const ctl::Observation* const> observations) const {
  out += "{\"type\":\"observe\"";
  out += id_and_job_;
  out += ",\"trial\":";
  AppendInt(out, trial);
  out += ",\"tick\":";
  AppendInt(out, tick);
  out += ",\"time_s\":";
  AppendNumber(out, time_s);
  out += ",\"vehicles\":[";
  for (std::size_t i = 0; i < observations.size(); ++i) {
    if (i > 0) out += ',';
    AppendObservation(out, indices[i], *observations[i]);
  }
  out += "]}\n";
}

Result<ControllerStart> ReadControllerStart(const json& message) {
  const std::string path = "controller_start";
  try {
    ControllerStart start;
    const json& job = Field(message, "job_id", path);
    if (!job.is_string()) Fail(path + ".job_id", "expected a string, got " + Describe(job));
    start.job_id = job.get<std::string>();
    start.trial = IntegerField(message, "trial", path, 0, std::numeric_limits<std::int64_t>::max());
    if (message.contains("variant")) {
      start.variant = static_cast<int>(IntegerField(message, "variant", path, 0, std::numeric_limits<int>::max()));
    }
    const json& vehicles = ArrayField(message, "vehicles", path);
    for (std::size_t i = 0; i < vehicles.size(); ++i) {
      const std::string p = Index(path + ".vehicles", i);
      ControllerStart::Vehicle v;
      v.index = static_cast<int>(IntegerField(vehicles[i], "index", p, 0, std::numeric_limits<int>::max()));
      const json& name = Field(vehicles[i], "name", p);
      if (!name.is_string()) Fail(p + ".name", "expected a string, got " + Describe(name));
      v.name = name.get<std::string>();
      const json& command = Field(vehicles[i], "command", p);
      const auto level = command.is_string() ? ctl::ParseCommandLevel(command.get_ref<const std::string&>())
                                             : std::optional<ctl::CommandLevel>();
      if (!level) {
        Fail(p + ".command", "expected wrench, rotor_thrusts, attitude_thrust or velocity, got " + Describe(command));
      }
      v.level = *level;
      v.setup = ReadSetup(Field(vehicles[i], "setup", p), p + ".setup");
      start.vehicles.push_back(std::move(v));
    }
    return start;
  } catch (const ReadFailure& f) {
    return Error(f.message);
  } catch (const json::exception& e) {
    return Error(path + ": " + e.what());
  }
}

ctl::CommandLevel ObserveReader::LevelOf(int index) const {
  for (const auto& [i, level] : levels_) {
    if (i == index) return level;
  }
  return ctl::CommandLevel::kWrench;
}

bool ObserveReader::ReadLine(std::string_view line) {
  Cursor c(line);
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  constexpr std::int64_t kMaxInt = std::numeric_limits<int>::max();
  if (!c.Lit("{\"type\":\"observe\",\"id\":") || !c.SkipId() || !c.Lit(",\"job_id\":") || !c.SkipString() ||
      !c.Lit(",\"trial\":") || !c.Integer(trial_, 0, kMax) || !c.Lit(",\"tick\":") || !c.Integer(tick_, 0, kMax) ||
      !c.Lit(",\"time_s\":") || !c.Number(time_s_) || !c.Lit(",\"vehicles\":")) {
    return false;
  }
  std::size_t count = 0;
  const bool ok = c.List([&](std::size_t i) {
    if (vehicles_.size() <= i) vehicles_.resize(i + 1);
    count = i + 1;
    Vehicle& v = vehicles_[i];
    ctl::Observation& o = v.observation;
    std::int64_t index = 0;
    std::int64_t segment = 0;
    std::size_t features = 0;
    Eigen::Vector4d q;
    if (!c.Lit("{\"index\":") || !c.Integer(index, 0, kMaxInt) || !c.Lit(",\"features\":")) return false;
    if (!c.List([&](std::size_t k) {
          if (v.features.size() <= k) v.features.resize(k + 1);
          features = k + 1;
          ctl::FeatureSample& f = v.features[k];
          return c.Lit("{\"pixel_px\":") && c.Vector<2>(f.pixel_px) && c.Lit(",\"normalized\":") &&
                 c.Vector<2>(f.normalized) && c.Lit(",\"depth_m\":") && c.Number(f.depth_m) && c.Lit(",\"valid\":") &&
                 c.Bool(f.valid) && c.Lit("}");
        })) {
      return false;
    }
    v.features.resize(features);
    if (!c.Lit(",\"desired\":") || !ReadGoalFast(c, v.desired) || !c.Lit(",\"segment\":") ||
        !c.Integer(segment, 0, kMaxInt) || !c.Lit(",\"goal_changed\":") || !c.Bool(o.goal_changed) ||
        !c.Lit(",\"goal_yaw_rad\":") || !c.Number(o.goal_yaw_rad) || !c.Lit(",\"p_W_m\":") || !c.Vector<3>(o.p_W_m) ||
        !c.Lit(",\"v_W_mps\":") || !c.Vector<3>(o.v_W_mps) || !c.Lit(",\"q_WB\":") || !c.Vector<4>(q) ||
        !c.Lit(",\"rpy_rad\":") || !c.Vector<3>(o.rpy_rad) || !c.Lit(",\"omega_B_radps\":") ||
        !c.Vector<3>(o.omega_B_radps) || !c.Lit(",\"specific_force_B_mps2\":") ||
        !c.Vector<3>(o.specific_force_B_mps2) || !c.Lit(",\"last_command\":") || !c.Vector<4>(o.last_command.value) ||
        !c.Lit("}")) {
      return false;
    }
    v.index = static_cast<int>(index);
    o.tick = tick_;
    o.time_s = time_s_;
    o.features = v.features;
    o.desired = v.desired;
    o.segment = static_cast<int>(segment);
    o.q_WB = Eigen::Quaterniond(q(0), q(1), q(2), q(3));
    o.last_command.level = LevelOf(v.index);
    return true;
  });
  if (!ok || !c.Lit("}") || !c.AtEnd()) return false;
  count_ = count;
  return true;
}

void ObserveReader::SetLevels(const ControllerStart& start) {
  levels_.clear();
  for (const auto& v : start.vehicles) levels_.emplace_back(v.index, v.level);
}

Status ObserveReader::Read(const json& message) {
  const std::string path = "observe";
  try {
    trial_ = IntegerField(message, "trial", path, 0, std::numeric_limits<std::int64_t>::max());
    tick_ = IntegerField(message, "tick", path, 0, std::numeric_limits<std::int64_t>::max());
    time_s_ = NumberField(message, "time_s", path);
    const json& vehicles = ArrayField(message, "vehicles", path);
    count_ = vehicles.size();
    if (vehicles_.size() < count_) vehicles_.resize(count_);
    for (std::size_t i = 0; i < count_; ++i) {
      const json& jv = vehicles[i];
      const std::string p = Index(path + ".vehicles", i);
      Vehicle& v = vehicles_[i];
      v.index = static_cast<int>(IntegerField(jv, "index", p, 0, std::numeric_limits<int>::max()));
      const json& features = ArrayField(jv, "features", p);
      v.features.resize(features.size());
      for (std::size_t k = 0; k < features.size(); ++k) {
        const std::string fp = Index(p + ".features", k);
        ctl::FeatureSample& f = v.features[k];
        f.pixel_px = VectorField<2>(features[k], "pixel_px", fp);
        f.normalized = VectorField<2>(features[k], "normalized", fp);
        f.depth_m = NumberField(features[k], "depth_m", fp);
        f.valid = BoolField(features[k], "valid", fp);
      }
      ReadGoal(ArrayField(jv, "desired", p), p + ".desired", v.desired);
      ctl::Observation& o = v.observation;
      o.tick = tick_;
      o.time_s = time_s_;
      o.features = v.features;
      o.desired = v.desired;
      o.segment = static_cast<int>(IntegerField(jv, "segment", p, 0, std::numeric_limits<int>::max()));
      o.goal_changed = BoolField(jv, "goal_changed", p);
      o.goal_yaw_rad = NumberField(jv, "goal_yaw_rad", p);
      o.p_W_m = VectorField<3>(jv, "p_W_m", p);
      o.v_W_mps = VectorField<3>(jv, "v_W_mps", p);
      const Eigen::Vector4d q = VectorField<4>(jv, "q_WB", p);
      o.q_WB = Eigen::Quaterniond(q(0), q(1), q(2), q(3));
      o.rpy_rad = VectorField<3>(jv, "rpy_rad", p);
      o.omega_B_radps = VectorField<3>(jv, "omega_B_radps", p);
      o.specific_force_B_mps2 = VectorField<3>(jv, "specific_force_B_mps2", p);
      o.last_command.value = VectorField<4>(jv, "last_command", p);
      o.last_command.level = LevelOf(v.index);
    }
    return {};
  } catch (const ReadFailure& f) {
    return Error(f.message);
  } catch (const json::exception& e) {
    return Error(path + ": " + e.what());
  }
}

bool ReadCommandLine(std::string_view line, protocol::Request& request) {
  Cursor c(line);
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  if (!c.Lit("{\"type\":\"command\",\"id\":")) return false;
  json id;
  if (c.Peek('"')) {
    std::string_view text;
    if (!c.PlainString(text, protocol::kMaxIdBytes)) return false;
    id = std::string(text);
  } else {
    std::int64_t number = 0;
    if (!c.Integer(number, std::numeric_limits<std::int64_t>::min(), kMax)) return false;
    id = number;
  }
  protocol::CommandRequest command;
  std::string_view job_id;
  if (!c.Lit(",\"job_id\":") || !c.PlainString(job_id, protocol::kMaxJobIdBytes) || job_id.empty() ||
      !c.Lit(",\"trial\":") || !c.Integer(command.trial, 0, kMax) || !c.Lit(",\"tick\":") ||
      !c.Integer(command.tick, 0, kMax) || !c.Lit(",\"commands\":")) {
    return false;
  }
  const bool ok = c.List([&](std::size_t i) {
    command.commands.resize(i + 1);
    std::array<double, 4>& v = command.commands[i];
    if (!c.Lit("[")) return false;
    for (std::size_t k = 0; k < 4; ++k) {
      if ((k > 0 && !c.Lit(",")) || c.Peek('n') || !c.Number(v[k])) return false;  // null: the parser's message
    }
    return c.Lit("]");
  });
  if (!ok || !c.Lit("}") || !c.AtEnd()) return false;
  command.job_id = std::string(job_id);
  request.id = std::move(id);
  request.body = std::move(command);
  return true;
}

void AppendCommand(std::string& out, const json& id, std::string_view job_id, std::int64_t trial, std::int64_t tick,
                   std::span<const ctl::Command> commands) {
  out += "{\"type\":\"command\",\"id\":";
  out += JsonText(id);
  out += ",\"job_id\":";
  out += JsonText(json(std::string(job_id)));
  out += ",\"trial\":";
  AppendInt(out, trial);
  out += ",\"tick\":";
  AppendInt(out, tick);
  out += ",\"commands\":[";
  for (std::size_t i = 0; i < commands.size(); ++i) {
    if (i > 0) out += ',';
    Put(out, commands[i].value);
  }
  out += "]}\n";
}

}  // namespace servobench::server::lockstep
