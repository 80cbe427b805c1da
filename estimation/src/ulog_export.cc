// PX4 ULog -> flight log: see ulog_export.h.
#include "servobench/estimation/ulog_export.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <numeric>
#include <unordered_map>
#include <utility>

#include <Eigen/Geometry>

namespace servobench::estimation {

namespace {

constexpr double kUsToS = 1e-6;
constexpr std::size_t kMaxTicks = 100'000'000;

enum Signal {
  kAngularVelocity, kSpecificForce, kAttitude, kVelocity, kPosition, kMotors, kThrust, kTorque, kLandDetected,
  kNumSignals
};
constexpr std::array<const char*, kNumSignals> kSignalNames = {
    "angular_velocity", "specific_force", "attitude", "velocity", "position",
    "motors",           "thrust",         "torque",   "land_detected"};
constexpr std::array<std::size_t, kNumSignals> kSignalDims = {3, 3, 4, 3, 3, 4, 1, 3, 3};
bool IsHeld(int signal) { return signal == kMotors || signal == kThrust || signal == kTorque; }
// Published on change only: held without an age limit, not part of the time
// base, unknown (NaN) before its first sample.
bool IsEvent(int signal) { return signal == kLandDetected; }

struct Series {
  std::vector<double> t_us;
  std::vector<double> values;  // dim per sample
};

struct Candidate {
  const UlogSignalSource* source = nullptr;
  UlogMotorKind motor_kind = UlogMotorKind::kNormalized;
  bool in_log = false;
  std::string field_error;
  Series series;
};

struct Binding {
  int signal = 0;
  std::size_t candidate = 0;
  std::shared_ptr<const UlogTopicLayout> layout;  // keeps the field pointers alive
  std::vector<std::pair<const UlogField*, std::uint32_t>> fields;
  std::vector<double> scale;
};

class ExportVisitor final : public UlogVisitor {
 public:
  explicit ExportVisitor(const UlogExportMapping& m) {
    auto add = [&](int signal, const std::vector<UlogSignalSource>& sources) {
      for (const UlogSignalSource& s : sources) {
        Candidate c;
        c.source = &s;
        candidates_[signal].push_back(std::move(c));
      }
    };
    add(kAngularVelocity, m.angular_velocity);
    add(kSpecificForce, m.specific_force);
    add(kAttitude, m.attitude);
    add(kVelocity, m.velocity);
    add(kPosition, m.position);
    for (const UlogMotorSource& s : m.motors) {
      Candidate c;
      c.source = &s.signal;
      c.motor_kind = s.kind;
      candidates_[kMotors].push_back(std::move(c));
    }
    add(kThrust, m.thrust);
    add(kTorque, m.torque);
    add(kLandDetected, m.land_detected);
  }

  void OnParameter(const UlogParameter& p) override {
    if (p.is_default || p.in_data_section) return;
    if (auto v = UlogScalarValue(p.type, p.value)) params_[p.name] = *v;
  }

  bool OnSubscription(const UlogSubscription& sub) override {
    auto& bindings = bindings_[sub.msg_id];
    bindings.clear();
    for (int signal = 0; signal < kNumSignals; ++signal) {
      for (std::size_t ci = 0; ci < candidates_[signal].size(); ++ci) {
        Candidate& c = candidates_[signal][ci];
        if (c.source->topic != sub.name || c.source->multi_id != sub.multi_id) continue;
        c.in_log = true;
        Binding b;
        b.signal = signal;
        b.candidate = ci;
        b.layout = sub.layout;
        for (const std::string& name : c.source->fields) {
          std::uint32_t element = 0;
          const UlogField* f = sub.layout->FindField(name, &element);
          if (f == nullptr) {
            c.field_error = "topic '" + sub.name + "' has no field '" + name + "'";
            b.fields.clear();
            break;
          }
          b.fields.emplace_back(f, element);
        }
        if (b.fields.empty()) continue;
        b.scale = c.source->scale;
        b.scale.resize(b.fields.size(), 1.0);
        bindings.push_back(std::move(b));
      }
    }
    return !bindings.empty();
  }

  void OnUnsubscription(const UlogSubscription& sub) override { bindings_.erase(sub.msg_id); }

  void OnData(const UlogSample& sample) override {
    auto it = bindings_.find(sample.subscription->msg_id);
    if (it == bindings_.end()) return;
    for (const Binding& b : it->second) {
      Series& s = candidates_[b.signal][b.candidate].series;
      s.t_us.push_back(static_cast<double>(sample.timestamp_us));
      for (std::size_t i = 0; i < b.fields.size(); ++i) {
        s.values.push_back(sample.Value(*b.fields[i].first, b.fields[i].second) * b.scale[i]);
      }
    }
  }

  std::array<std::vector<Candidate>, kNumSignals> candidates_;
  std::map<std::string, double> params_;

 private:
  std::unordered_map<std::uint16_t, std::vector<Binding>> bindings_;
};

// Sorts a series by time (logs are nearly always ordered already).
void SortByTime(Series* s, std::size_t dim) {
  if (std::is_sorted(s->t_us.begin(), s->t_us.end())) return;
  std::vector<std::size_t> order(s->t_us.size());
  std::iota(order.begin(), order.end(), 0);
  // (time, index) keeps equal timestamps in file order.
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return s->t_us[a] < s->t_us[b] || (s->t_us[a] == s->t_us[b] && a < b);
  });
  Series sorted;
  sorted.t_us.reserve(order.size());
  sorted.values.reserve(s->values.size());
  for (std::size_t i : order) {
    sorted.t_us.push_back(s->t_us[i]);
    sorted.values.insert(sorted.values.end(), s->values.begin() + static_cast<std::ptrdiff_t>(i * dim),
                         s->values.begin() + static_cast<std::ptrdiff_t>((i + 1) * dim));
  }
  *s = std::move(sorted);
}

// Walks one series forward in time.
class Cursor {
 public:
  Cursor(const Series* s, std::size_t dim) : s_(s), dim_(dim) {}
  // Index of the newest sample at or before t (t >= first sample).
  std::size_t Seek(double t_us) {
    while (i_ + 1 < s_->t_us.size() && s_->t_us[i_ + 1] <= t_us) ++i_;
    return i_;
  }
  [[nodiscard]] const double* At(std::size_t i) const { return s_->values.data() + i * dim_; }
  [[nodiscard]] const Series& series() const { return *s_; }

 private:
  const Series* s_;
  std::size_t dim_;
  std::size_t i_ = 0;
};

Eigen::Vector3d FrdToFlu(const double* v, bool convert) {
  return convert ? Eigen::Vector3d(v[0], -v[1], -v[2]) : Eigen::Vector3d(v[0], v[1], v[2]);
}

// What the export uses: the chosen candidate per signal (-1: none), the PWM
// mapping and the resampling time base.
struct Plan {
  std::array<int, kNumSignals> chosen{};
  bool use_wrench = false;
  const Candidate* motors = nullptr;
  std::array<double, 4> pwm_min{}, pwm_max{};
  double t0 = 0.0, t1 = 0.0;  // log time (us)
  double step_us = 0.0;
  double n_ticks = 0.0;
};

// "topic[0].{...}: not in the log; ..." for an error naming the candidates tried.
std::string Tried(const std::vector<Candidate>& candidates) {
  std::string out;
  for (const Candidate& c : candidates) {
    if (!out.empty()) out += "; ";
    out += c.source->Describe() + ": ";
    if (!c.in_log) out += "not in the log";
    else if (!c.field_error.empty()) out += c.field_error;
    else out += std::to_string(c.series.t_us.size()) + " sample(s)";
  }
  return out.empty() ? std::string("no candidate topics mapped") : out;
}

// Per signal the first candidate with enough samples (2 to interpolate, 1 to hold).
std::array<int, kNumSignals> FirstWithData(const std::array<std::vector<Candidate>, kNumSignals>& cands) {
  std::array<int, kNumSignals> chosen;
  chosen.fill(-1);
  for (int signal = 0; signal < kNumSignals; ++signal) {
    const std::size_t need = IsHeld(signal) || IsEvent(signal) ? 1 : 2;
    for (std::size_t ci = 0; ci < cands[signal].size(); ++ci) {
      if (cands[signal][ci].series.t_us.size() >= need) {
        chosen[signal] = static_cast<int>(ci);
        break;
      }
    }
  }
  return chosen;
}

// Chooses the candidates (an error when a required signal or every actuator
// signal is missing), sorts their series and names them in the report.
Status ChooseSignals(ExportVisitor& visitor, const UlogExportMapping& mapping, Plan& plan, UlogExportReport* report) {
  auto& cands = visitor.candidates_;
  auto& chosen = plan.chosen;
  chosen = FirstWithData(cands);
  for (int signal : {kAngularVelocity, kSpecificForce, kAttitude}) {
    if (chosen[signal] < 0) {
      return Error(std::string("no ") + kSignalNames[signal] + " in the log (tried " + Tried(cands[signal]) +
                   "); name the topic in a mapping file (--mapping)");
    }
  }
  const bool wrench_scaled = std::isfinite(mapping.thrust_n_per_unit) &&
                             std::all_of(mapping.torque_nm_per_unit.begin(), mapping.torque_nm_per_unit.end(),
                                         [](double v) { return std::isfinite(v); });
  plan.use_wrench = wrench_scaled && chosen[kThrust] >= 0 && chosen[kTorque] >= 0;
  if (!plan.use_wrench) {
    if (chosen[kThrust] >= 0 && chosen[kTorque] >= 0) {
      report->notes.push_back("thrust/torque setpoints found but not written: set thrust_n_per_unit and "
                              "torque_nm_per_unit in the mapping (PX4 logs them normalised)");
    }
    chosen[kThrust] = chosen[kTorque] = -1;
  }
  if (chosen[kMotors] < 0 && !plan.use_wrench) {
    return Error("no actuator signal in the log: motors (tried " + Tried(cands[kMotors]) + ")" +
                 (wrench_scaled ? ", thrust (tried " + Tried(cands[kThrust]) + "), torque (tried " +
                                      Tried(cands[kTorque]) + ")"
                                : std::string(", and thrust/torque setpoints need thrust_n_per_unit and "
                                              "torque_nm_per_unit in the mapping")));
  }
  const std::array<std::string*, kNumSignals> report_fields = {
      &report->angular_velocity, &report->specific_force, &report->attitude, &report->velocity,
      &report->position,         &report->motors,         &report->thrust,   &report->torque,
      &report->land_detected};
  for (int signal = 0; signal < kNumSignals; ++signal) {
    if (chosen[signal] < 0) continue;
    Candidate& c = cands[signal][static_cast<std::size_t>(chosen[signal])];
    SortByTime(&c.series, kSignalDims[signal]);
    *report_fields[signal] = c.source->Describe();
  }
  plan.motors = chosen[kMotors] >= 0 ? &cands[kMotors][static_cast<std::size_t>(chosen[kMotors])] : nullptr;
  return {};
}

// PWM -> [0, 1] per PX4 motor, when the motors are PWM outputs.
Status MapPwm(const ExportVisitor& visitor, const UlogExportMapping& mapping, Plan& plan, UlogExportReport* report) {
  if (plan.motors == nullptr || plan.motors->motor_kind != UlogMotorKind::kPwm) return {};
  // Per-channel PWM_MAIN_MIN<i> (PX4 >= 1.12; -1 there means "use the global one"), then
  // PWM_MAIN_MIN (1.12), then PWM_MIN (<= 1.11); likewise for MAX.
  auto param = [&](std::initializer_list<std::string> names, std::optional<double> override_value, double fallback,
                   bool* defaulted) {
    if (override_value) return *override_value;
    for (const std::string& name : names) {
      if (auto it = visitor.params_.find(name); it != visitor.params_.end() && it->second >= 0) return it->second;
    }
    *defaulted = true;
    return fallback;
  };
  auto& pwm_min = plan.pwm_min;
  auto& pwm_max = plan.pwm_max;
  bool defaulted = false;
  for (int j = 0; j < 4; ++j) {
    const std::string n = std::to_string(j + 1);
    pwm_min[j] = param({"PWM_MAIN_MIN" + n, "PWM_MAIN_MIN", "PWM_MIN"}, mapping.pwm_min_us, 1000.0, &defaulted);
    pwm_max[j] = param({"PWM_MAIN_MAX" + n, "PWM_MAIN_MAX", "PWM_MAX"}, mapping.pwm_max_us, 2000.0, &defaulted);
    if (!(pwm_max[j] > pwm_min[j])) {
      return Error("PWM range of motor " + n + ": max " + std::to_string(pwm_max[j]) + " us must exceed min " +
                   std::to_string(pwm_min[j]) + " us (set pwm_min_us / pwm_max_us in the mapping)");
    }
  }
  if (defaulted) report->notes.push_back("PWM range not in the log's parameters: 1000-2000 us assumed");
  report->pwm_min_us = pwm_min;
  report->pwm_max_us = pwm_max;
  return {};
}

// The interval where every used signal has data, and its ticks.
Status FindTimeBase(const std::array<std::vector<Candidate>, kNumSignals>& cands, const UlogExportMapping& mapping,
                    Plan& plan) {
  double t0 = -std::numeric_limits<double>::infinity();
  double t1 = std::numeric_limits<double>::infinity();
  for (int signal = 0; signal < kNumSignals; ++signal) {
    if (plan.chosen[signal] < 0 || IsEvent(signal)) continue;
    const Series& s = cands[signal][static_cast<std::size_t>(plan.chosen[signal])].series;
    t0 = std::max(t0, s.t_us.front());
    t1 = std::min(t1, s.t_us.back());
  }
  if (!(t1 > t0)) {
    return Error("the mapped topics have no common time interval (latest start " + std::to_string(t0 * kUsToS) +
                 " s, earliest end " + std::to_string(t1 * kUsToS) + " s)");
  }
  const double step_us = 1e6 / mapping.rate_hz;
  const double n_ticks = std::floor((t1 - t0) / step_us) + 1;
  if (n_ticks > static_cast<double>(kMaxTicks)) {
    return Error("the common interval (" + std::to_string((t1 - t0) * kUsToS) + " s) at " +
                 std::to_string(mapping.rate_hz) + " Hz gives more than 1e8 rows; lower --rate-hz");
  }
  plan.t0 = t0;
  plan.t1 = t1;
  plan.step_us = step_us;
  plan.n_ticks = n_ticks;
  return {};
}

// The signals at one tick: held commands, interpolated vectors, slerped attitude.
struct Tick {
  std::array<Eigen::Vector4d, kNumSignals> value;
  std::array<bool, kNumSignals> missing{};  // an optional signal in a gap: NaN in this row
  bool drop_gap = false, drop_hold = false;
};

// Linear interpolation between samples a and b (slerp for the attitude; NaN
// when a quaternion is far from unit).
Eigen::Vector4d Interpolate(int signal, const double* a, const double* b, double alpha) {
  Eigen::Vector4d out;
  if (signal == kAttitude) {
    Eigen::Quaterniond qa(a[0], a[1], a[2], a[3]), qb(b[0], b[1], b[2], b[3]);
    const double na = qa.norm(), nb = qb.norm();
    if (!(na > 0.5 && na < 2.0 && nb > 0.5 && nb < 2.0)) {
      out.setConstant(std::numeric_limits<double>::quiet_NaN());
      return out;
    }
    const Eigen::Quaterniond q = qa.normalized().slerp(alpha, qb.normalized());
    return Eigen::Vector4d(q.w(), q.x(), q.y(), q.z());
  }
  out.setZero();
  for (std::size_t d = 0; d < kSignalDims[signal]; ++d) {
    out[static_cast<Eigen::Index>(d)] = a[d] + alpha * (b[d] - a[d]);
  }
  return out;
}

Tick SampleTick(std::array<std::optional<Cursor>, kNumSignals>& cursors, double t, double max_gap_us,
                double max_hold_us) {
  Tick tick;
  for (int signal = 0; signal < kNumSignals; ++signal) {
    if (!cursors[signal]) continue;
    Cursor& c = *cursors[signal];
    const std::size_t dim = kSignalDims[signal];
    const std::size_t i = c.Seek(t);
    const Series& s = c.series();
    if (IsEvent(signal)) {
      tick.missing[signal] = t < s.t_us.front();
      tick.value[signal].setZero();
      for (std::size_t d = 0; d < dim; ++d) tick.value[signal][static_cast<Eigen::Index>(d)] = c.At(i)[d];
      continue;
    }
    if (IsHeld(signal)) {
      if (t - s.t_us[i] > max_hold_us) tick.drop_hold = true;
      tick.value[signal].setZero();
      for (std::size_t d = 0; d < dim; ++d) tick.value[signal][static_cast<Eigen::Index>(d)] = c.At(i)[d];
      continue;
    }
    const std::size_t j = std::min(i + 1, s.t_us.size() - 1);
    const double dt = s.t_us[j] - s.t_us[i];
    if (dt > max_gap_us) {
      if (signal == kVelocity || signal == kPosition) {
        tick.missing[signal] = true;
      } else {
        tick.drop_gap = true;
      }
    }
    const double alpha = dt > 0 ? std::clamp((t - s.t_us[i]) / dt, 0.0, 1.0) : 1.0;
    tick.value[signal] = Interpolate(signal, c.At(i), c.At(j), alpha);
  }
  return tick;
}

// One flight-log row from a tick's values, in servobench's frames.
FlightLogSample MakeRow(const Tick& tick, double t, const Plan& plan, const UlogExportMapping& mapping,
                        const FlightLogColumns& columns) {
  const bool convert = mapping.convert_frames;
  const auto& value = tick.value;
  FlightLogSample row;
  row.t_s = (t - plan.t0) * kUsToS;
  const Eigen::Vector4d& q = value[kAttitude];
  row.q_WB = convert ? Eigen::Quaterniond(q[0], q[1], -q[2], -q[3]) : Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
  row.omega_B_radps = FrdToFlu(value[kAngularVelocity].data(), convert);
  row.specific_force_B_mps2 = FrdToFlu(value[kSpecificForce].data(), convert);
  if (columns.velocity && !tick.missing[kVelocity]) row.v_W_mps = FrdToFlu(value[kVelocity].data(), convert);
  if (columns.position && !tick.missing[kPosition]) row.p_W_m = FrdToFlu(value[kPosition].data(), convert);
  if (columns.motor_u) {
    for (int r = 0; r < 4; ++r) {
      const int px4 = mapping.motor_order[static_cast<std::size_t>(r)];
      double u = value[kMotors][px4];
      if (plan.motors->motor_kind == UlogMotorKind::kPwm) {
        u = (u - plan.pwm_min[px4]) / (plan.pwm_max[px4] - plan.pwm_min[px4]);
      }
      row.motor_u[r] = std::isfinite(u) ? std::clamp(u, 0.0, 1.0) : 0.0;
    }
  }
  if (columns.on_ground && !tick.missing[kLandDetected]) {
    const Eigen::Vector4d& l = value[kLandDetected];  // landed, ground_contact, maybe_landed
    row.on_ground = l[0] != 0.0 || l[1] != 0.0 || l[2] != 0.0 ? 1.0 : 0.0;
  }
  if (plan.use_wrench) {
    row.thrust_cmd_n = value[kThrust][0] * mapping.thrust_n_per_unit;
    const Eigen::Vector3d tau = FrdToFlu(value[kTorque].data(), convert);
    for (int a = 0; a < 3; ++a) row.tau_cmd_nm[a] = tau[a] * mapping.torque_nm_per_unit[static_cast<std::size_t>(a)];
  }
  return row;
}

bool RowFinite(const FlightLogSample& row, bool use_wrench) {
  return row.q_WB.coeffs().allFinite() && row.omega_B_radps.allFinite() && row.specific_force_B_mps2.allFinite() &&
         (!use_wrench || (std::isfinite(row.thrust_cmd_n) && row.tau_cmd_nm.allFinite()));
}

// The resampled log; ticks in a gap, with a stale command or a non-finite
// value are dropped and counted in the report.
Result<FlightLog> Resample(ExportVisitor& visitor, const Plan& plan, const UlogExportMapping& mapping,
                           const std::string& source, UlogExportReport* report) {
  auto& cands = visitor.candidates_;
  std::array<std::optional<Cursor>, kNumSignals> cursors;
  for (int signal = 0; signal < kNumSignals; ++signal) {
    if (plan.chosen[signal] >= 0) {
      cursors[signal].emplace(&cands[signal][static_cast<std::size_t>(plan.chosen[signal])].series,
                              kSignalDims[signal]);
    }
  }
  const double max_gap_us = mapping.max_gap_s * 1e6;
  const double max_hold_us = mapping.max_hold_s * 1e6;

  FlightLog log;
  log.source = source + " (PX4 ULog; t_s = 0 at log time " + std::to_string(plan.t0 * kUsToS) + " s)";
  log.columns.velocity = plan.chosen[kVelocity] >= 0;
  log.columns.position = plan.chosen[kPosition] >= 0;
  log.columns.motor_u = plan.chosen[kMotors] >= 0;
  log.columns.wrench_cmd = plan.use_wrench;
  log.columns.on_ground = plan.chosen[kLandDetected] >= 0;
  log.samples.reserve(static_cast<std::size_t>(plan.n_ticks));

  for (std::size_t k = 0; k < static_cast<std::size_t>(plan.n_ticks); ++k) {
    const double t = plan.t0 + static_cast<double>(k) * plan.step_us;
    const Tick tick = SampleTick(cursors, t, max_gap_us, max_hold_us);
    if (tick.drop_gap) {
      ++report->dropped_gap;
      continue;
    }
    if (tick.drop_hold) {
      ++report->dropped_hold;
      continue;
    }
    const FlightLogSample row = MakeRow(tick, t, plan, mapping, log.columns);
    if (!RowFinite(row, plan.use_wrench)) {
      ++report->dropped_nonfinite;
      continue;
    }
    log.samples.push_back(row);
  }
  if (log.samples.empty()) {
    return Error("no row survived the resampling (" + std::to_string(report->dropped_gap) + " dropped for gaps > " +
                 std::to_string(mapping.max_gap_s) + " s, " + std::to_string(report->dropped_hold) +
                 " for commands older than " + std::to_string(mapping.max_hold_s) + " s, " +
                 std::to_string(report->dropped_nonfinite) + " for non-finite values)");
  }
  return log;
}

Result<FlightLog> Export(ExportVisitor& visitor, const UlogExportMapping& mapping, const std::string& source,
                         UlogExportReport* report) {
  Plan plan;
  if (Status chosen = ChooseSignals(visitor, mapping, plan, report); !chosen) return chosen.error();
  if (Status pwm = MapPwm(visitor, mapping, plan, report); !pwm) return pwm.error();
  if (Status base = FindTimeBase(visitor.candidates_, mapping, plan); !base) return base.error();
  Result<FlightLog> log = Resample(visitor, plan, mapping, source, report);
  if (!log) return log;
  const Px4Geometry geometry = GeometryFromPx4Parameters(visitor.params_, mapping.motor_order);
  report->geometry = geometry.geometry;
  report->geometry_note = geometry.note;
  report->t0_log_s = plan.t0 * kUsToS;
  report->t1_log_s = plan.t1 * kUsToS;
  report->ticks = log->samples.size();
  return log;
}

template <typename ParseFn>
Result<FlightLog> Run(ParseFn parse, const std::string& source, const UlogExportMapping& mapping,
                      UlogExportReport* report) {
  UlogExportReport local;
  if (report == nullptr) report = &local;
  *report = UlogExportReport{};
  if (Status invalid = mapping.Validate(); !invalid) return Error("mapping: " + invalid.error().message);
  ExportVisitor visitor(mapping);
  report->parse = parse(visitor);
  if (!report->parse.ok()) return Error(report->parse.error);
  if (report->parse.status == UlogParseStatus::kTruncated) report->notes.push_back(report->parse.error);
  return Export(visitor, mapping, source, report);
}

}  // namespace

Px4Geometry GeometryFromPx4Parameters(const std::map<std::string, double>& parameters,
                                      const std::array<int, 4>& motor_order) {
  const auto get = [&](const std::string& name) -> std::optional<double> {
    const auto it = parameters.find(name);
    return it == parameters.end() ? std::nullopt : std::optional<double>(it->second);
  };
  const std::optional<double> count = get("CA_ROTOR_COUNT");
  if (!count) return {std::nullopt, "the log has no CA_ROTOR_COUNT (PX4 < 1.13 logs only SYS_AUTOSTART / MAV_TYPE)"};
  if (*count != 4.0) {
    return {std::nullopt, "CA_ROTOR_COUNT = " + std::to_string(static_cast<int>(*count)) +
                              ": identification models quadrotors (4 rotors)"};
  }
  RotorGeometry g;
  g.layout = RotorLayout::kList;
  double km_sum = 0.0, km_min = 1e9, km_max = 0.0;
  for (std::size_t i = 0; i < 4; ++i) {
    const std::string p = "CA_ROTOR" + std::to_string(motor_order[i]) + "_";
    const std::optional<double> px = get(p + "PX"), py = get(p + "PY"), pz = get(p + "PZ"), km = get(p + "KM");
    if (!px || !py || !km) return {std::nullopt, "CA_ROTOR_COUNT = 4 but " + p + "PX/PY/KM are missing"};
    if (*km == 0.0) return {std::nullopt, p + "KM = 0: no spin direction"};
    g.positions_m[i] = Eigen::Vector3d(*px, -*py, pz && *pz != 0.0 ? -*pz : 0.0);
    g.spin[i] = *km < 0.0 ? 1.0 : -1.0;
    km_sum += std::abs(*km);
    km_min = std::min(km_min, std::abs(*km));
    km_max = std::max(km_max, std::abs(*km));
  }
  g.yaw_moment_per_thrust_m = km_sum / 4.0;
  const bool km_differ = km_max > km_min * 1.0001;
  for (std::size_t i = 0; i < 4 && km_differ; ++i)
    g.rotor_yaw_moment_per_thrust_m[i] = std::abs(*get("CA_ROTOR" + std::to_string(motor_order[i]) + "_KM"));
  if (Status err = g.Validate("CA_ROTOR*: "); !err) return {std::nullopt, err.error().message};
  std::string note = "from the log's CA_ROTOR* parameters";
  if (km_differ) note += " (the rotors' |KM| differ, " + std::to_string(km_min) + " to " + std::to_string(km_max) +
                         " m: kept per rotor, their mean is the common c)";
  return {g, note};
}

std::string UlogSignalSource::Describe() const {
  std::string out = topic + "[" + std::to_string(multi_id) + "].{";
  for (std::size_t i = 0; i < fields.size(); ++i) {
    if (i > 0) out += ',';
    if (i < scale.size() && scale[i] != 1.0) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%g*", scale[i]);
      out += buf;
    }
    out += fields[i];
  }
  return out + "}";
}

std::string_view ToString(UlogMotorKind kind) { return kind == UlogMotorKind::kPwm ? "pwm" : "normalized"; }

Status UlogExportMapping::Validate() const {
  auto check = [](const char* name, const std::vector<UlogSignalSource>& sources, std::size_t dim,
                  bool required) -> Status {
    if (required && sources.empty()) return Error(std::string(name) + ": needs at least one topic");
    for (std::size_t i = 0; i < sources.size(); ++i) {
      const UlogSignalSource& s = sources[i];
      const std::string where = std::string(name) + "[" + std::to_string(i) + "]";
      if (s.topic.empty()) return Error(where + ".topic: must not be empty");
      if (s.fields.size() != dim) {
        return Error(where + ".fields: needs " + std::to_string(dim) + " field(s), got " + std::to_string(s.fields.size()));
      }
      for (const std::string& f : s.fields) {
        if (f.empty()) return Error(where + ".fields: a field name is empty");
      }
      if (!s.scale.empty() && s.scale.size() != dim) {
        return Error(where + ".scale: needs " + std::to_string(dim) + " value(s), got " + std::to_string(s.scale.size()));
      }
      for (double v : s.scale) {
        if (!std::isfinite(v)) return Error(where + ".scale: must be finite");
      }
    }
    return {};
  };
  for (const Status& r : {check("angular_velocity", angular_velocity, 3, true), check("specific_force", specific_force, 3, true),
                 check("attitude", attitude, 4, true), check("velocity", velocity, 3, false),
                 check("position", position, 3, false), check("thrust", thrust, 1, false),
                 check("torque", torque, 3, false), check("land_detected", land_detected, 3, false)}) {
    if (!r) return r;
  }
  std::vector<UlogSignalSource> motor_signals;
  for (const UlogMotorSource& m : motors) motor_signals.push_back(m.signal);
  if (Status r = check("motors", motor_signals, 4, false); !r) return r;
  std::array<int, 4> sorted = motor_order;
  std::sort(sorted.begin(), sorted.end());
  if (sorted != std::array<int, 4>{0, 1, 2, 3}) return Error("motor_order: must be a permutation of 0, 1, 2, 3");
  if (!(rate_hz > 0 && rate_hz <= 10000)) return Error("rate_hz: must be in (0, 10000], got " + std::to_string(rate_hz));
  if (!(max_gap_s > 0)) return Error("max_gap_s: must be > 0, got " + std::to_string(max_gap_s));
  if (!(max_hold_s > 0)) return Error("max_hold_s: must be > 0, got " + std::to_string(max_hold_s));
  if (!std::isnan(thrust_n_per_unit) && !(thrust_n_per_unit > 0 && std::isfinite(thrust_n_per_unit))) {
    return Error("thrust_n_per_unit: must be > 0, got " + std::to_string(thrust_n_per_unit));
  }
  for (int a = 0; a < 3; ++a) {
    const double v = torque_nm_per_unit[static_cast<std::size_t>(a)];
    if (!std::isnan(v) && !(v > 0 && std::isfinite(v))) {
      return Error("torque_nm_per_unit[" + std::to_string(a) + "]: must be > 0, got " + std::to_string(v));
    }
  }
  if (pwm_min_us && !std::isfinite(*pwm_min_us)) return Error("pwm_min_us: must be finite");
  if (pwm_max_us && !std::isfinite(*pwm_max_us)) return Error("pwm_max_us: must be finite");
  if (pwm_min_us && pwm_max_us && !(*pwm_max_us > *pwm_min_us)) {
    return Error("pwm_max_us: must exceed pwm_min_us (" + std::to_string(*pwm_min_us) + "), got " +
           std::to_string(*pwm_max_us));
  }
  return {};
}

Result<FlightLog> ExportUlog(const std::filesystem::path& path, const UlogExportMapping& mapping,
                             UlogExportReport* report, const UlogParseOptions& options) {
  return Run([&](UlogVisitor& v) { return ParseUlogFile(path, v, options); }, path.filename().string(), mapping,
             report);
}

Result<FlightLog> ExportUlog(std::span<const std::uint8_t> bytes, const UlogExportMapping& mapping,
                             UlogExportReport* report, const UlogParseOptions& options) {
  return Run([&](UlogVisitor& v) { return ParseUlog(bytes, v, options); }, "ULog bytes", mapping, report);
}

}  // namespace servobench::estimation
