// The field tables of `vehicles[i].controller` and its sections (ibvs,
// reference, mpc, pid, offset_free, excitation). See schema_tables.cc for
// what the columns mean.
#include "schema_blocks.h"

namespace servobench::server::schema {

// ------------------------------------------------------------ controller

const Block& Controller() {
  static const Block b{"vehicles[i].controller", {
      {.key = "type", .type = "string", .default_text = "`ibvs_mpc`",
       .range = "a registered type or `remote`",
       .meaning = "the built-ins `ibvs_mpc` (the paper's scheme), `ibvs_pid` (IBVS velocity tracked by a cascaded "
                  "PID) and `ibvs_mpc_offset_free` (the paper's MPC with a disturbance estimate); a plugin's type "
                  "(`--plugin LIB.so`, `servobench-server --plugin-dir`); or `remote`, a controller driven by a "
                  "client over the protocol ([docs/controllers.md](../docs/controllers.md))"},
      {.key = "params", .type = "map", .default_text = "none",
       .meaning = "the controller type's own parameters, checked by the type (a plugin's); built-ins and `remote` "
                  "take none"},
      {.key = "command", .type = "enum", .default_text = "**required** for `remote`",
       .range = "`wrench`, `rotor_thrusts`, `attitude_thrust`, `velocity`",
       .meaning = "what the remote client commands; only for `remote` (other types declare their level)"},
      {.key = "inner_loop", .type = "enum", .default_text = "`mpc`",
       .meaning = "what tracks a `velocity` command (the `mpc` or `pid` section configures it); only for plugin and "
                  "remote types",
       .values = {"mpc", "pid"}},
      {.key = "ibvs", .type = "map", .default_text = "see `controller.ibvs`", .meaning = "the IBVS law, Eq. (4)"},
      {.key = "reference", .type = "map", .default_text = "see `controller.reference`",
       .meaning = "the MPC reference x*, Eq. (18)-(19); `reference.max_speed_mps` also bounds a `velocity` command "
                  "(30 m/s when unset)"},
      {.key = "mpc", .type = "map", .default_text = "see `controller.mpc`",
       .meaning = "the MPC, Eq. (28); `ibvs_mpc` and `ibvs_mpc_offset_free`, and the `velocity` inner loop"},
      {.key = "pid", .type = "map", .default_text = "see `controller.pid`",
       .meaning = "the cascaded PID; `ibvs_pid`, the `velocity` inner loop with `inner_loop: pid`, and the attitude "
                  "and rate loops that close an `attitude_thrust` command (its tilt limit, thrust range and max rate "
                  "also clip that command)"},
      {.key = "offset_free", .type = "map", .default_text = "see `controller.offset_free`",
       .meaning = "the disturbance observer; `ibvs_mpc_offset_free` only"},
      {.key = "excitation", .type = "map", .default_text = "absent (none)",
       .meaning = "a multisine added to the commanded wrench, for identification flights"},
      {.key = "model", .type = "map or file name", .default_text = "the truth",
       .meaning = "what the controller believes, see `controller.model`"},
  }};
  return b;
}

const Block& Ibvs() {
  static const Block b{"vehicles[i].controller.ibvs", {
      {.key = "gain", .type = "number", .unit = "1/s", .default_text = "0.5", .range = "> 0",
       .meaning = "eta (constant gain)"},
      {.key = "adaptive_gain", .type = "map", .default_text = "absent",
       .meaning = "present = adaptive gain on (ViSP's), see `controller.ibvs.adaptive_gain`"},
      {.key = "depth", .type = "enum", .default_text = "`current`", .meaning = "depth in L_s",
       .values = {"current", "desired", "mean"}},
      {.key = "min_features", .type = "integer", .default_text = "4", .range = "[3, number of target points]",
       .meaning = "fewer usable points = feature loss"},
      {.key = "max_features", .type = "integer", .default_text = "16",
       .range = ">= `min_features` and >= number of target points (upper bound: `IbvsOptions::Validate`)",
       .meaning = "workspace capacity"},
  }};
  return b;
}

const Block& AdaptiveGain() {
  static const Block b{"vehicles[i].controller.ibvs.adaptive_gain", {
      {.key = "at_zero", .type = "number", .unit = "1/s", .default_text = "1.0", .range = "> `at_infinity`",
       .meaning = "eta at zero error"},
      {.key = "at_infinity", .type = "number", .unit = "1/s", .default_text = "0.3", .range = "> 0",
       .meaning = "eta for large errors"},
      {.key = "slope_at_zero", .type = "number", .default_text = "30", .range = "> 0", .meaning = "-eta'(0)"},
  }};
  return b;
}

const Block& Reference() {
  static const Block b{"vehicles[i].controller.reference", {
      {.key = "lever_arm", .type = "bool", .default_text = "false",
       .meaning = "include omega x p_BC (the paper ignores it)"},
      {.key = "body_rates", .type = "enum", .default_text = "`zero`",
       .meaning = "`paper` is Eq. (19); zero rates are consistent with the zero attitude of (18), see "
                  "[docs/architecture.md](../docs/architecture.md#reference-attitude-and-body-rates)",
       .values = {"zero", "paper"}},
      {.key = "max_speed_mps", .type = "number", .unit = "m/s", .default_text = "0", .range = ">= 0",
       .meaning = "limit of the reference speed; 0 = no limit"},
  }};
  return b;
}

const Block& Mpc() {
  static const Block b{"vehicles[i].controller.mpc", {
      {.key = "horizon", .type = "integer", .unit = "steps", .default_text = "10", .range = "[1, 1000]", .meaning = "N"},
      {.key = "q_x", .type = "[9]", .default_text = "[100, 100, 100, 1, 1, 1, 1, 1, 1]", .range = "each > 0",
       .meaning = "diag Q_x over [v_W, roll/pitch/yaw, body rates] (the paper: eigenvalues in [1, 100])"},
      {.key = "q_u", .type = "[4]", .default_text = "[2, 2, 2, 1]", .range = "each > 0",
       .meaning = "diag Q_u over [tau_x, tau_y, tau_z, nu_z] (the paper: [1, 2])"},
      {.key = "tilt_limit_deg", .type = "number", .unit = "deg", .default_text = "20 (pi/9)",
       .range = "(0, 85.9) (1.5 rad)", .meaning = "|roll|, |pitch|"},
      {.key = "yaw_limit_deg", .type = "number", .unit = "deg", .default_text = "20", .range = "> 0",
       .meaning = "|yaw - held yaw|"},
      {.key = "min_thrust_n", .type = "number", .unit = "N", .default_text = "4 x believed `min_thrust_n`",
       .range = ">= 0, < believed m g", .meaning = "nu_min"},
      {.key = "max_thrust_to_weight", .type = "number",
       .default_text = "min(4, 4 x believed `max_thrust_n` / (believed m g))", .range = "> 1",
       .meaning = "nu_max = this x m g; the default never asks for more than the believed rotors give"},
      {.key = "arm_length_m", .type = "number", .unit = "m", .default_text = "believed `rotors.arm_length_m`",
       .range = "> 0",
       .meaning = "a_l in |tau_xy| <= nu_z a_l / 4. Not given with a believed `rotors.list`: per-axis bounds "
                  "|tau_x| <= k_x nu_z, |tau_y| <= k_y nu_z from the geometry (docs/architecture.md, rotor geometry)"},
      {.key = "yaw_torque_limit_nm", .type = "number", .unit = "N m", .default_text = "0.2", .range = "> 0",
       .meaning = "|tau_z| (not in the paper)"},
      {.key = "terminal", .type = "enum", .default_text = "`riccati`",
       .meaning = "terminal cost Q_f only; the paper's x_N = x*_N (29); or Q_f + L1 penalty",
       .values = {"riccati", "equality", "soft"}},
      {.key = "soft_terminal_weight", .type = "number", .default_text = "1e4", .range = "> 0",
       .meaning = "rho of `soft`"},
      {.key = "max_iterations", .type = "integer", .default_text = "2000", .range = ">= 1",
       .meaning = "active-set changes per solve"},
      {.key = "feasibility_tolerance", .type = "number", .default_text = "1e-9", .range = "(0, 1e-3)",
       .meaning = "of the active-set QP solver"},
      {.key = "warm_start", .type = "bool", .default_text = "true",
       .meaning = "start each solve from the last active set"},
      {.key = "fallback", .type = "enum", .default_text = "`terminal_cost`",
       .meaning = "what happens when a solve is not `solved`: re-solve with the `riccati` terminal "
                  "(`terminal_cost`), or apply the next input of the last solved plan open loop (`shifted_plan`); "
                  "when that is not possible either, the saturated LQR of the same weights (always defined, closed "
                  "loop). Every such tick counts in `solver.fallbacks`",
       .values = {"terminal_cost", "shifted_plan"}},
  }};
  return b;
}

const Block& Pid() {
  constexpr std::string_view kBelief = "from the belief, as for `mpc`";
  static const Block b{"vehicles[i].controller.pid", {
      {.key = "velocity_kp", .type = "[3]", .unit = "1/s", .default_text = "[4, 4, 6]",
       .meaning = "velocity loop, proportional"},
      {.key = "velocity_ki", .type = "[3]", .unit = "1/s²", .default_text = "[3, 3, 9]",
       .meaning = "velocity loop, integral"},
      {.key = "velocity_integral_limit_mps2", .type = "number", .unit = "m/s²", .default_text = "2",
       .meaning = "anti-windup bound of the velocity integral"},
      {.key = "integral_on_model_error", .type = "bool", .default_text = "true",
       .meaning = "integrate the error of a lagged model of the velocity response, not the raw error"},
      {.key = "model_lag_s", .type = "[3]", .unit = "s", .default_text = "[0.07, 0.07, 0.01]",
       .meaning = "lag of that model per axis"},
      {.key = "attitude_kp", .type = "[3]", .unit = "1/s", .default_text = "[12, 12, 3]",
       .meaning = "attitude loop, proportional"},
      {.key = "rate_kp", .type = "[3]", .unit = "1/s", .default_text = "[25, 25, 10]",
       .range = "each > 0, < 1 / `world.control_period_s`", .meaning = "rate loop, proportional"},
      {.key = "rate_ki", .type = "[3]", .unit = "1/s²", .default_text = "[0, 0, 0]", .meaning = "rate loop, integral"},
      {.key = "rate_kd", .type = "[3]", .default_text = "[0, 0, 0]", .meaning = "rate loop, derivative"},
      {.key = "rate_integral_limit_dps2", .type = "number", .unit = "deg/s²", .default_text = "286.5 (5 rad/s²)",
       .meaning = "anti-windup bound of the rate integral"},
      {.key = "gyroscopic_compensation", .type = "bool", .default_text = "true",
       .meaning = "add omega x M omega to the torque"},
      {.key = "max_rate_dps", .type = "number", .unit = "deg/s", .default_text = "171.9 (3 rad/s)",
       .meaning = "body-rate setpoint limit"},
      {.key = "tilt_limit_deg", .type = "number", .unit = "deg", .default_text = "20", .range = "(0, 85.9) (1.5 rad)",
       .meaning = "|roll|, |pitch| setpoint limit"},
      {.key = "min_thrust_n", .type = "number", .unit = "N", .default_text = kBelief,
       .range = ">= 0, < believed m g", .meaning = "thrust range"},
      {.key = "max_thrust_to_weight", .type = "number", .default_text = kBelief, .meaning = "thrust range"},
      {.key = "arm_length_m", .type = "number", .unit = "m", .default_text = kBelief,
       .meaning = "roll/pitch torque limit (per axis from a believed `rotors.list` when not given)"},
      {.key = "yaw_torque_limit_nm", .type = "number", .unit = "N m", .default_text = "0.2",
       .meaning = "|tau_z|"},
  }};
  return b;
}

const Block& OffsetFree() {
  static const Block b{"vehicles[i].controller.offset_free", {
      {.key = "observer_time_constant_s", .type = "number", .unit = "s", .default_text = "0.3", .range = "[2 h, 100]",
       .meaning = "T: both observer poles at exp(-h / T) (l_1 = 1 - p^2, l_2 = (1 - p)^2 / h); smaller reacts faster "
                  "and passes more velocity noise into the thrust"},
      {.key = "max_disturbance_mps2", .type = "number", .unit = "m/s²", .default_text = "3", .range = "(0, 20]",
       .meaning = "clamp of the estimate per axis (anti-windup, e.g. on the ground)"},
  }};
  return b;
}

const Block& Excitation() {
  static const Block b{"vehicles[i].controller.excitation", {
      {.key = "torque_rms_nm", .type = "[3]", .unit = "N m", .default_text = "[0, 0, 0]", .range = "each in [0, 1]",
       .meaning = "RMS of the multisine on each torque"},
      {.key = "thrust_rms_n", .type = "number", .unit = "N", .default_text = "0", .range = "[0, 20]",
       .meaning = "RMS of the multisine on the total thrust"},
      {.key = "min_frequency_hz", .type = "number", .unit = "Hz", .default_text = "0.2", .range = "> 0",
       .meaning = "lowest sine"},
      {.key = "max_frequency_hz", .type = "number", .unit = "Hz", .default_text = "8",
       .range = "(`min_frequency_hz`, control rate / 4]", .meaning = "highest sine"},
      {.key = "components", .type = "integer", .default_text = "6", .range = "[1, 64]", .meaning = "sines per channel"},
      {.key = "start_s", .type = "number", .unit = "s", .default_text = "0", .range = "0 <= start < end",
       .meaning = "when the excitation starts"},
      {.key = "end_s", .type = "number", .unit = "s", .default_text = "the end of the run",
       .meaning = "when it ends"},
      {.key = "ramp_s", .type = "number", .unit = "s", .default_text = "1", .range = ">= 0, <= (end - start) / 2",
       .meaning = "fade in and out"},
  }};
  return b;
}

}  // namespace servobench::server::schema
