// Files `servobench run` writes from an EpisodeRecording: the per-vehicle
// time series CSV, the flight log CSV (docs/identification.md "Flight-log CSV", read back by
// estimation/), and PNG plots drawn by gnuplot.
//
// Every writer returns a Status: ok on success, else an Error whose message
// names the path it could not create or write; none throws.
//
// Numbers are written with std::to_chars in shortest round-trip form, so
// strtod of a field gives back the recorded double exactly; a NaN is written
// as `nan` (strtod reads it back as NaN), booleans as 0/1. Vehicle names are
// made file-safe for file names: characters outside [A-Za-z0-9._-] become '_'.
//
// Time series, `<dir>/<vehicle>.csv`, one row per control tick, columns in
// this order (names are stable):
//   t_s, segment,
//   p_W_m_x, p_W_m_y, p_W_m_z, v_W_mps_x, v_W_mps_y, v_W_mps_z,
//   q_WB_w, q_WB_x, q_WB_y, q_WB_z, roll_rad, pitch_rad, yaw_rad,
//   omega_B_radps_x, omega_B_radps_y, omega_B_radps_z,
//   specific_force_B_mps2_x, specific_force_B_mps2_y, specific_force_B_mps2_z,
//   v_c_x_mps, v_c_y_mps, v_c_z_mps, w_c_x_radps, w_c_y_radps, w_c_z_radps   (IBVS twist, camera frame)
//   v_ref_W_mps_x, v_ref_W_mps_y, v_ref_W_mps_z,
//   tau_x_cmd_nm, tau_y_cmd_nm, tau_z_cmd_nm, thrust_cmd_n,
//   rotor0_cmd_n .. rotor3_cmd_n, rotor0_thrust_n .. rotor3_thrust_n,
//   feature_rms_px, num_visible, num_used,
//   solve_us, iterations, mpc_status, mpc_solved, fallback, features_lost, mixer_saturated,
//   then per target point i = 0 .. num_points-1:
//   f<i>_u_px, f<i>_v_px   true pixel (nan when not in view),
//   f<i>_err_px            |pixel - goal pixel of the tick's segment| (nan when not in view).
//
// Flight log, one file per vehicle, one row per control tick: the format of
// estimation/flight_log.h (written by estimation::WriteFlightLogCsv, read back
// by `servobench identify`). Row k holds what a real vehicle would log at t_k:
// the ESTIMATOR's velocity, attitude, body rates and specific force (with the
// scenario's estimate_noise; the truth for a kinematic vehicle), the true
// position (the simulated estimator has none), the wrench commanded at t_k
// (thrust_cmd_n, tau_*_cmd_nm), the mixer's rotor commands rotor<i>_cmd_n
// applied over [t_k, t_k + h], and the true rotor thrusts rotor<i>_thrust_n
// at t_k. The time series CSV above keeps the true state.
//
// Plots (WritePlots), per vehicle in <dir>:
//   <vehicle>_feature_error.png  each feature's pixel error vs time (the
//                                paper's Fig. 3a), segment boundaries dashed;
//   <vehicle>_velocity.png       v_W x/y/z against v_ref_W (Fig. 3b);
//   <vehicle>_image_plane.png    the features' image-plane tracks over the
//                                image_width_px x image_height_px image, start
//                                (circle) and each segment's goal (cross);
//   <vehicle>_path.png           path from above (x-y) and from the side (x-z),
//                                start and segment goals marked.
// Curves are decimated to at most 2000 points (every k-th tick plus the last).
// gnuplot (`gnuplot-nox`, terminal pngcairo) draws them from a script with
// inline datablocks, written to a temporary file in <dir> and deleted after
// (not a pipe: gnuplot reads a pipe one byte per syscall, 4x slower); up to
// four gnuplot processes run in parallel for many vehicles, about 25-30 ms of
// CPU per plot. Without gnuplot on PATH the result is the error
// "plots: gnuplot not found; install gnuplot-nox".
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "servobench/common/result.h"
#include "servobench/estimation/flight_log.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/engine/recording.h"

namespace servobench::server {

// One CSV per vehicle, `<dir>/<vehicle>.csv`; creates dir. Vehicles are
// written in parallel (up to 8 threads, one file each).
[[nodiscard]] Status WriteTimeSeriesCsv(const EpisodeRecording& recording,
                                                           const std::filesystem::path& dir);

// The flight log of one vehicle in memory (what WriteFlightLogCsv writes).
[[nodiscard]] estimation::FlightLog ToFlightLog(const VehicleRecording& vehicle);
// The flight log of one vehicle; creates the parent directory.
[[nodiscard]] Status WriteFlightLogCsv(const VehicleRecording& vehicle,
                                                          const std::filesystem::path& file);

// The flight logs of a run: with one vehicle exactly `file`; with several,
// `<stem>_<vehicle><extension>` beside it (e.g. log_quad0.csv, log_quad1.csv);
// written in parallel like the time series.
[[nodiscard]] Status WriteFlightLogs(const EpisodeRecording& recording,
                                                        const std::filesystem::path& file);
// The path WriteFlightLogs uses for vehicle `vehicle_name` of a run with `num_vehicles`.
[[nodiscard]] std::filesystem::path FlightLogPath(const std::filesystem::path& file,
                                                  const std::string& vehicle_name, std::size_t num_vehicles);

// Four PNGs per vehicle (see above); creates dir.
[[nodiscard]] Status WritePlots(const EpisodeRecording& recording, const RunMetrics& metrics,
                                                   const std::filesystem::path& dir);

// File-safe form of a vehicle name (see above).
[[nodiscard]] std::string FileSafeName(const std::string& name);

}  // namespace servobench::server
