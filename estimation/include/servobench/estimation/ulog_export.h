// PX4 ULog -> servobench flight log (flight_log.h): the signals
// identification needs, taken from mapped topics, converted to servobench's
// frames and resampled onto one time base. One streaming pass over the file
// (ulog.h); only the mapped topics' samples are kept.
//
// Signals (each a list of candidate topics; the first one the log holds with
// data is used, so one mapping serves current and older PX4 logs):
//   angular velocity   vehicle_angular_velocity.xyz, else sensor_combined.gyro_rad            (FRD, rad/s)
//   specific force     sensor_combined.accelerometer_m_s2, else vehicle_acceleration.xyz     (FRD, m/s^2)
//   attitude           vehicle_attitude.q (w, x, y, z; rotates FRD body -> NED world)
//   velocity           vehicle_local_position.vx/vy/vz (NED, m/s)          optional
//   position           vehicle_local_position.x/y/z (NED, m)               optional
//   motor commands     actuator_motors.control[0..3] (normalised thrust, PX4 >= 1.14), else
//                      actuator_outputs.output[0..3] (PWM, us; mapped to [0, 1] with the log's
//                      PWM_MAIN_MIN<i>/PWM_MAIN_MAX<i>, else PWM_MAIN_MIN/MAX, else PWM_MIN/MAX (PX4 <= 1.11),
//                      else 1000/2000 us)
//   thrust / torque    vehicle_thrust_setpoint.xyz[2] (x -1), vehicle_torque_setpoint.xyz, else
//                      actuator_controls_0.control[3] / control[0..2] (normalised); written only
//                      when the mapping gives thrust_n_per_unit and torque_nm_per_unit, because
//                      PX4 logs them without units.
//   ground contact     vehicle_land_detected.landed/ground_contact/maybe_landed -> on_ground (1 when
//                      any is set), held from each sample (PX4 publishes it on change), optional;
//                      identification uses it to keep only the airborne part of the log
// At least one actuator signal (motors or thrust/torque) is required.
//
// Frames. PX4: world NED, body FRD. servobench (docs/architecture.md): world z up, body
// x forward, y left, z up (FLU). Both conversions are the rotation by pi
// about x, T = diag(1, -1, -1): the servobench world is NWU (x north, y west,
// z up), vectors become T v = (x, -y, -z), and R_WB = T R_NED,FRD T, i.e. the
// quaternion (w, x, y, z) -> (w, x, -y, -z). In hover the specific force is
// then about (0, 0, +9.81). Yaw keeps its angle with the opposite sign
// convention (counter-clockwise from north seen from above).
// Motors. servobench's rotor order (physics/rotor.h) is PX4's quad-x order
// (0 front-right, 1 rear-left, 2 front-left, 3 rear-right), so the default
// motor_order is the identity: servobench rotor i = PX4 motor motor_order[i].
// Other airframes set motor_order. Disarmed actuator_motors values (NaN) are
// written as 0 (rotor stopped); commands are clamped to [0, 1].
//
// Resampling. Time base t_k = t0 + k / rate_hz over [t0, t1], where t0 is
// the latest first sample and t1 the earliest last sample of all used
// signals (where every mapped topic has data). Vectors: linear interpolation
// between the neighbouring samples; attitude: slerp (shortest path) of the
// normalised quaternions; commands (motors, thrust/torque): zero-order hold of
// the newest sample at or before t_k, as the actuators saw them. A tick is
// dropped (the CSV time stays increasing, just not uniform) when an
// required interpolated signal's neighbouring samples are more than
// max_gap_s apart, when a held command is older than max_hold_s, or when a
// required value is not finite; the report counts them. An optional signal
// (velocity, position) in a gap is written as NaN in that row instead. t_s = 0 at t0; the report holds t0 in
// log time.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "servobench/common/result.h"
#include "servobench/estimation/flight_log.h"
#include "servobench/estimation/identification.h"
#include "servobench/estimation/ulog.h"

namespace servobench::estimation {

// One topic instance and the element names to read ("xyz[0]", "vx").
struct UlogSignalSource {
  std::string topic;
  std::uint8_t multi_id = 0;
  std::vector<std::string> fields;
  std::vector<double> scale;  // per field; empty = all 1

  [[nodiscard]] std::string Describe() const;  // "vehicle_attitude[0].{q[0],q[1],...}"
};

enum class UlogMotorKind { kNormalized, kPwm };
[[nodiscard]] std::string_view ToString(UlogMotorKind kind);

struct UlogMotorSource {
  UlogSignalSource signal;  // 4 fields, PX4 motor order
  UlogMotorKind kind = UlogMotorKind::kNormalized;
};

struct UlogExportMapping {
  std::vector<UlogSignalSource> angular_velocity = {
      {"vehicle_angular_velocity", 0, {"xyz[0]", "xyz[1]", "xyz[2]"}, {}},
      {"sensor_combined", 0, {"gyro_rad[0]", "gyro_rad[1]", "gyro_rad[2]"}, {}}};
  std::vector<UlogSignalSource> specific_force = {
      {"sensor_combined", 0, {"accelerometer_m_s2[0]", "accelerometer_m_s2[1]", "accelerometer_m_s2[2]"}, {}},
      {"vehicle_acceleration", 0, {"xyz[0]", "xyz[1]", "xyz[2]"}, {}}};
  std::vector<UlogSignalSource> attitude = {{"vehicle_attitude", 0, {"q[0]", "q[1]", "q[2]", "q[3]"}, {}}};
  std::vector<UlogSignalSource> velocity = {{"vehicle_local_position", 0, {"vx", "vy", "vz"}, {}}};
  std::vector<UlogSignalSource> position = {{"vehicle_local_position", 0, {"x", "y", "z"}, {}}};
  std::vector<UlogMotorSource> motors = {
      {{"actuator_motors", 0, {"control[0]", "control[1]", "control[2]", "control[3]"}, {}}, UlogMotorKind::kNormalized},
      {{"actuator_outputs", 0, {"output[0]", "output[1]", "output[2]", "output[3]"}, {}}, UlogMotorKind::kPwm}};
  std::vector<UlogSignalSource> thrust = {{"vehicle_thrust_setpoint", 0, {"xyz[2]"}, {-1.0}},
                                          {"actuator_controls_0", 0, {"control[3]"}, {}}};
  std::vector<UlogSignalSource> torque = {{"vehicle_torque_setpoint", 0, {"xyz[0]", "xyz[1]", "xyz[2]"}, {}},
                                          {"actuator_controls_0", 0, {"control[0]", "control[1]", "control[2]"}, {}}};
  // Three flags; any non-zero one means on the ground (column on_ground).
  std::vector<UlogSignalSource> land_detected = {
      {"vehicle_land_detected", 0, {"landed", "ground_contact", "maybe_landed"}, {}}};
  // Units of the normalised setpoints; NaN: thrust/torque are not written.
  double thrust_n_per_unit = std::numeric_limits<double>::quiet_NaN();
  std::array<double, 3> torque_nm_per_unit = {std::numeric_limits<double>::quiet_NaN(),
                                              std::numeric_limits<double>::quiet_NaN(),
                                              std::numeric_limits<double>::quiet_NaN()};
  std::array<int, 4> motor_order = {0, 1, 2, 3};  // servobench rotor i <- PX4 motor motor_order[i]
  std::optional<double> pwm_min_us;  // override the log's PWM parameters
  std::optional<double> pwm_max_us;
  double rate_hz = 100.0;
  double max_gap_s = 0.3;  // PX4's default profile logs attitude at ~20 Hz, local position at ~10 Hz
  double max_hold_s = 0.5;
  bool convert_frames = true;  // false: write PX4's NED/FRD values unchanged (for inspection)

  // ok when valid, else the Error "field: reason, got value".
  [[nodiscard]] Status Validate() const;
};

struct UlogExportReport {
  // The candidate used per signal ("" when none).
  std::string angular_velocity, specific_force, attitude, velocity, position, motors, thrust, torque, land_detected;
  double t0_log_s = 0.0;  // log time (s since boot) of t_s = 0
  double t1_log_s = 0.0;
  std::size_t ticks = 0;
  std::size_t dropped_gap = 0;      // interpolation gap > max_gap_s
  std::size_t dropped_hold = 0;     // held command older than max_hold_s
  std::size_t dropped_nonfinite = 0;
  std::array<double, 4> pwm_min_us{}, pwm_max_us{};  // PWM mapping used (per PX4 motor), when motors are PWM
  std::vector<std::string> notes;   // fallbacks taken (PWM defaults, ...)
  // The rotor geometry of the log's CA_ROTOR* parameters, in the CSV's rotor
  // order; nullopt when the log has none (geometry_note says why).
  std::optional<RotorGeometry> geometry;
  std::string geometry_note;
  UlogParseResult parse;
};

// PX4's control-allocation geometry (PX4 >= 1.13): CA_ROTOR_COUNT and per
// rotor i CA_ROTOR{i}_PX/PY/PZ (m, body FRD) and CA_ROTOR{i}_KM (yaw moment
// per thrust, m; > 0 turning counter-clockwise seen from above). Converted to
// servobench's FLU body, (x, y, z) -> (x, -y, -z), with spin cw when KM < 0
// (sigma = -sign(KM)) and c = the mean |KM|; servobench rotor i is PX4
// rotor motor_order[i]. nullopt with a note when the log has no CA_ROTOR_COUNT
// (older logs: only SYS_AUTOSTART / MAV_TYPE), a count other than 4, a
// rotor with KM = 0 (no spin direction) or a geometry RotorGeometry::Validate
// refuses; the note also says when the rotors' KM differ.
struct Px4Geometry {
  std::optional<RotorGeometry> geometry;
  std::string note;
};
[[nodiscard]] Px4Geometry GeometryFromPx4Parameters(const std::map<std::string, double>& parameters,
                                                    const std::array<int, 4>& motor_order = {0, 1, 2, 3});

// The log as a FlightLog, or an error naming what is missing (the signal,
// the candidates tried, a topic's missing field) or why the file cannot be
// read. `report` (optional) is filled as far as the export got, also on an
// error. `options` carries progress and allow_truncated_end.
[[nodiscard]] Result<FlightLog> ExportUlog(const std::filesystem::path& path, const UlogExportMapping& mapping,
                                           UlogExportReport* report = nullptr, const UlogParseOptions& options = {});
[[nodiscard]] Result<FlightLog> ExportUlog(std::span<const std::uint8_t> bytes, const UlogExportMapping& mapping,
                                           UlogExportReport* report = nullptr, const UlogParseOptions& options = {});

}  // namespace servobench::estimation
