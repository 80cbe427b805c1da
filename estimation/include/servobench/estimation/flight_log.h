// The flight log: servobench's recorded-flight format (docs/identification.md
// "Flight-log CSV"), read and written as CSV. Logs recorded by the simulator
// (`servobench run --log`) and logs converted from real flights
// (`servobench log export`, PX4 ULog) share it; identification reads it.
//
// CSV: a header row, then one row per control tick, SI units, '.' decimals.
// Columns are found by name, in any order; unknown columns are ignored.
//
//   required
//     t_s                                   time (s), strictly increasing
//     q_w, q_x, q_y, q_z                    attitude quaternion body -> world (R_WB), normalised on read (when not already unit to 1e-12)
//     omega_x_radps, omega_y_radps, omega_z_radps   body rates, body frame (rad/s)
//     f_x_mps2, f_y_mps2, f_z_mps2          specific force (IMU), body frame (m/s^2)
//   and at least one actuator signal
//     rotor0_cmd_n .. rotor3_cmd_n          rotor thrust commands (N), what the mixer sent
//     motor0_u .. motor3_u                  normalised motor commands (throttle in [0, 1];
//                                           PX4 actuator_motors, or PWM mapped by the exporter)
//     thrust_cmd_n + tau_x_cmd_nm, tau_y_cmd_nm, tau_z_cmd_nm
//                                           commanded total thrust and body torques
//   optional
//     p_x_m, p_y_m, p_z_m                   position, world (m)
//     v_x_mps, v_y_mps, v_z_mps             velocity, world (m/s)
//     rotor0_thrust_n .. rotor3_thrust_n    true rotor thrusts (N), simulated logs only
//     on_ground                             1 on the ground (landed or in contact), 0 airborne,
//                                           nan unknown (PX4 vehicle_land_detected, by log export)
//
// Rotor order and layout are those of physics/rotor.h (the same geometry the
// identification takes as known). A column group is present only when all of
// its columns are; values in a present group must be finite, except the
// optional groups, where `nan` marks a tick without a value.
//
// Numbers are written in shortest round-trip form (std::to_chars), so a log
// written and read back is bit-identical.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "servobench/common/result.h"

namespace servobench::estimation {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct FlightLogSample {
  double t_s = 0.0;
  Eigen::Vector3d p_W_m = Eigen::Vector3d::Constant(kNaN);
  Eigen::Vector3d v_W_mps = Eigen::Vector3d::Constant(kNaN);
  Eigen::Quaterniond q_WB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d specific_force_B_mps2 = Eigen::Vector3d::Zero();
  double thrust_cmd_n = kNaN;                                   // nu_z
  Eigen::Vector3d tau_cmd_nm = Eigen::Vector3d::Constant(kNaN);  // body torques
  Eigen::Vector4d rotor_cmd_n = Eigen::Vector4d::Constant(kNaN);
  Eigen::Vector4d motor_u = Eigen::Vector4d::Constant(kNaN);
  Eigen::Vector4d rotor_thrust_n = Eigen::Vector4d::Constant(kNaN);
  double on_ground = kNaN;  // 1 on the ground, 0 airborne, NaN unknown (any non-zero value counts as ground)
};

// Which column groups a log holds (the writer writes exactly these).
struct FlightLogColumns {
  bool position = false;
  bool velocity = false;
  bool wrench_cmd = false;   // thrust_cmd_n + tau_*_cmd_nm
  bool rotor_cmd = false;    // rotor<i>_cmd_n
  bool motor_u = false;      // motor<i>_u
  bool rotor_thrust = false; // rotor<i>_thrust_n
  bool on_ground = false;    // on_ground
};

struct FlightLog {
  FlightLogColumns columns;
  std::vector<FlightLogSample> samples;
  std::string source;  // file it was read from, or what produced it
};

struct FlightLogRead {
  std::optional<FlightLog> log;  // set on success
  std::string error;             // "<name>: line 12, column f_x_mps2: not a number, got 'abc'" otherwise
};

// Parses CSV text; `name` prefixes errors (usually the file name).
[[nodiscard]] FlightLogRead ParseFlightLogCsv(std::string_view text, std::string_view name = "flight log");
// Reads a file; an unreadable file is an error naming it.
[[nodiscard]] FlightLogRead ReadFlightLogCsv(const std::filesystem::path& path);

// Writes the groups of log.columns (the required ones always); creates the
// parent directory. ok on success, else an Error naming the path.
[[nodiscard]] Status WriteFlightLogCsv(const FlightLog& log, const std::filesystem::path& path);
// The same text in memory.
[[nodiscard]] std::string FormatFlightLogCsv(const FlightLog& log);

}  // namespace servobench::estimation
