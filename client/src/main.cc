// servobench: the command-line front end.
//
//   servobench run SCENARIO.yaml [--json FILE] [--csv DIR] [--plots DIR] [--video DIR] [--log FILE] [--seed N] [--threads K]
//                  [--plugin LIB.so ...]
//   servobench mc SCENARIO.yaml [--trials N] [--jobs K] [--json FILE] [--plugin LIB.so ...]
//   servobench controllers [--plugin LIB.so ...]
//   servobench schema [--block NAME] [--update FILE.md]
//   servobench bench run SCENARIO.yaml [--repeat R] [--threads K] [--json FILE]
//   servobench suite [SUITE.yaml] [--controller TYPE[:PARAMS]]... [--plugin LIB.so]... [--server HOST:PORT]
//                    [--token-file F] [--trials N] [--jobs K] [--json FILE] [-q]
//   servobench submit SCENARIO.yaml [--server HOST:PORT] [--json FILE] [--detach] [--seed N] [--token-file F]
//   servobench fly SCENARIO.yaml --server HOST:PORT --controller TYPE [--params YAML] [--json FILE] [--mc]
//   servobench status|cancel|result JOB --server HOST:PORT
//   servobench results list|show JOB|compare JOB JOB|resubmit JOB --server HOST:PORT
//   servobench identify LOG.(csv|ulg) --mass-kg M [--geometry FILE] [--json FILE] -o MODEL.yaml
//   servobench log info FILE.ulg [--json] | log messages FILE.ulg
//   servobench log export FILE.ulg --csv OUT.csv [--mapping MAP.yaml] [--rate-hz R]
//   servobench bench mpc [--horizon N] [--terminal riccati|equality|soft]
//                        [--seeds K] [--repeat R] [--json FILE] [--horizon-sweep]
//   servobench bench mpc --controller ibvs_ltv_mpc [--horizon N] [--seeds K] [--steps S] [--repeat R] [--json FILE]
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "servobench/client/identify_command.h"
#include "servobench/client/log_command.h"
#include "servobench/client/ltv_mpc_bench.h"
#include "servobench/client/mpc_bench.h"
#ifdef SERVOBENCH_HAVE_SERVER
#include "servobench/client/fly.h"
#include "servobench/client/mc_command.h"
#include "servobench/client/plugins.h"
#include "servobench/client/remote.h"
#include "servobench/client/run_command.h"
#include "servobench/client/suite_command.h"
#include "servobench/server/scenario/schema.h"
#include "servobench/server/scenario/text_file.h"
#endif

namespace {

using servobench::client::MpcBenchConfig;
using servobench::client::MpcBenchReport;

void PrintReport(const MpcBenchReport& r, bool header) {
  if (header) {
    std::printf("%-4s %-9s %7s %8s %8s %8s %8s %8s %7s %7s  %s\n", "N", "terminal", "solves", "min_us", "p50_us",
                "mean_us", "p99_us", "max_us", "iters", "constr", "status");
  }
  std::string statuses;
  for (const auto& [name, count] : r.status_counts) {
    if (count == 0 && name != "solved") continue;
    if (!statuses.empty()) statuses += ", ";
    statuses += name + " " + std::to_string(count);
  }
  std::printf("%-4d %-9s %7d %8.2f %8.2f %8.2f %8.2f %8.2f %7.2f %6.1f%%  %s\n", r.config.horizon,
              std::string(servobench::controllers::ToString(r.config.terminal)).c_str(), r.solves, r.solve_us.min,
              r.solve_us.p50, r.solve_us.mean, r.solve_us.p99, r.solve_us.max, r.iterations_mean,
              100.0 * r.constrained_solves / std::max(1, r.solves), statuses.c_str());
}

int RunBenchMpc(MpcBenchConfig config, const std::string& terminal, bool sweep, const std::string& json_path) {
  auto parsed = servobench::controllers::ParseTerminalConstraint(terminal);
  if (!parsed) {
    std::fprintf(stderr, "error: --terminal: must be one of riccati, equality, soft; got '%s'\n", terminal.c_str());
    return 2;
  }
  config.terminal = *parsed;
  std::vector<int> horizons = sweep ? std::vector<int>{10, 20, 40, 80} : std::vector<int>{config.horizon};
  const bool tty = isatty(STDERR_FILENO);
  std::printf("servobench bench mpc: Sec. IV-A vehicle, %d seeds x %d steps, closed loop on the linear model,\n"
              "velocity errors in [-1, 1] m/s, warm start %s, fastest of %d repeat(s) per solve, one thread.\n\n",
              config.seeds, config.steps, config.warm_start ? "on" : "off", config.repeat);
  nlohmann::json sweep_json = nlohmann::json::array();
  MpcBenchReport report;
  bool first = true;
  for (int N : horizons) {
    config.horizon = N;
    auto progress = [&](int done, int total) {
      if (tty) std::fprintf(stderr, "\r  N = %d: %d / %d solves", N, done, total);
    };
    servobench::Result<MpcBenchReport> run = servobench::client::RunMpcBench(config, false, progress);
    if (!run) {
      std::fprintf(stderr, "error: %s\n", run.error().message.c_str());
      return 2;
    }
    report = std::move(run).value();
    if (tty) std::fprintf(stderr, "\r\033[K");
    PrintReport(report, first);
    first = false;
    sweep_json.push_back(servobench::client::ToJson(report));
    if (report.status_counts["infeasible"] > 0) {
      std::printf("     infeasible: %.1f%% of solves; time infeasible p50 %.2f us / max %.2f us vs feasible p50 "
                  "%.2f us / max %.2f us (ratio of p50 %.2f)\n",
                  100.0 * report.status_counts["infeasible"] / report.solves, report.solve_us_infeasible.p50,
                  report.solve_us_infeasible.max, report.solve_us_feasible.p50, report.solve_us_feasible.max,
                  report.solve_us_feasible.p50 > 0 ? report.solve_us_infeasible.p50 / report.solve_us_feasible.p50
                                                    : 0.0);
    }
  }
  std::printf("\ncolumns: solve time per MPC step in microseconds; iters = mean active-set changes per solve;\n"
              "constr = solves that had an active constraint. Paper (CVXGEN, 3.6 GHz i7): mean 1100 us, max 5800 us.\n");
  if (!json_path.empty()) {
    std::ofstream out(json_path);
    if (!out) {
      std::fprintf(stderr, "error: --json: cannot write '%s'\n", json_path.c_str());
      return 1;
    }
    out << (sweep ? nlohmann::json{{"sweep", sweep_json}} : sweep_json[0]).dump(2) << "\n";
  }
  return 0;
}

void PrintStatsRow(const char* what, const servobench::client::SolveStats& s) {
  std::printf("%-5s %8.2f %8.2f %8.2f %8.2f %8.2f\n", what, s.min, s.p50, s.mean, s.p99, s.max);
}

// `bench mpc --controller ibvs_ltv_mpc`: the LTV MPC's closed-loop set (ltv_mpc_bench.h).
int RunBenchLtvMpc(const servobench::client::LtvMpcBenchConfig& config, const std::string& json_path) {
  const bool tty = isatty(STDERR_FILENO);
  std::printf("servobench bench mpc --controller ibvs_ltv_mpc: Sec. IV-A vehicle, N = %d, 2 cases (lateral: eta 0.5,\n"
              "goal offsets up to 0.5 m; fov: eta 1.5, 1.0 m -> 0.35 m) x %d seeds x %d ticks, closed loop on the\n"
              "linear model with the exact projection, fastest of %d repeat(s) per solve, one thread.\n\n",
              config.horizon, config.seeds, config.steps, config.repeat);
  auto progress = [&](int done, int total) {
    if (tty) std::fprintf(stderr, "\r  %d / %d solves", done, total);
  };
  auto run = servobench::client::RunLtvMpcBench(config, false, progress);
  if (tty) std::fprintf(stderr, "\r\033[K");
  if (!run) {
    std::fprintf(stderr, "error: %s\n", run.error().message.c_str());
    return 2;
  }
  const servobench::client::LtvMpcBenchReport& r = *run;
  std::printf("%-5s %8s %8s %8s %8s %8s\n", "us", "min", "p50", "mean", "p99", "max");
  PrintStatsRow("qp", r.qp_us);
  PrintStatsRow("tick", r.tick_us);
  std::string statuses;
  for (const auto& [name, count] : r.status_counts) {
    if (count == 0 && name != "solved") continue;
    statuses += (statuses.empty() ? "" : ", ") + name + " " + std::to_string(count);
  }
  std::printf("\n%d solves: %s; iterations mean %.2f; %d constrained (%.1f%%), %d with image bounds active "
              "(%.1f%%)\n",
              r.solves, statuses.c_str(), r.iterations_mean, r.constrained_solves,
              100.0 * r.constrained_solves / std::max(1, r.solves), r.fov_active_solves,
              100.0 * r.fov_active_solves / std::max(1, r.solves));
  if (r.mismatches > 0) std::printf("warning: %d re-solves differ from the controller's solve\n", r.mismatches);
  std::printf("\nqp = the LTV QP solve alone; tick = the controller's whole Step (roll-out, linearisation, QP).\n"
              "iterations = active-set steps per solve. Target (N = 20): qp p50 <= 50 us, p99 <= 200 us.\n");
  if (!json_path.empty()) {
    std::ofstream out(json_path);
    if (!out) {
      std::fprintf(stderr, "error: --json: cannot write '%s'\n", json_path.c_str());
      return 1;
    }
    out << servobench::client::ToJson(r).dump(2) << "\n";
  }
  return 0;
}

// `bench mpc`: solve times of the MPC on the standard set. Returns `bench`, for `bench run`.
CLI::App* AddBenchMpcCommand(CLI::App& app, int& rc) {
  struct Options {
    MpcBenchConfig config;
    std::string terminal = "riccati";
    std::string json_path;
    bool sweep = false;
    bool no_warm_start = false;
    std::string controller = "ibvs_mpc";
  };
  const auto o = std::make_shared<Options>();
  auto* bench = app.add_subcommand("bench", "Measure the speed of servobench's components");
  bench->require_subcommand(1);
  auto* mpc = bench->add_subcommand(
      "mpc",
      "Solve-time statistics of the MPC QP (28) on the standard closed-loop set: the Sec. IV-A vehicle, K seeds x "
      "300 steps of the linear model from velocity errors in [-1, 1] m/s, warm-started, one thread. Tells whether "
      "the controller holds 100 Hz (10000 us per step) on this computer. With --controller ibvs_ltv_mpc: the LTV "
      "MPC's own closed-loop set instead (see --controller). Pin it to a core for stable numbers: "
      "taskset -c 0 servobench bench mpc --repeat 5");
  mpc->add_option("--horizon,-N", o->config.horizon, "MPC horizon N (steps of h = 0.01 s)")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  mpc->add_option("--terminal", o->terminal,
                  "Terminal formulation: riccati (cost Q_f only), equality (the paper's x_N = x*, Eq. 29; mostly "
                  "infeasible at N = 10), soft (exact L1 penalty on x_N - x*)")
      ->check(CLI::IsMember({"riccati", "equality", "soft"}))
      ->capture_default_str();
  mpc->add_option("--seeds", o->config.seeds, "Number of closed-loop runs (initial velocity errors)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  mpc->add_option("--steps", o->config.steps, "Solves per closed-loop run")->check(CLI::Range(1, 1000000))->capture_default_str();
  mpc->add_option("--repeat", o->config.repeat,
                  "Run the whole set R times and keep each solve's fastest time (removes the host's random stalls)")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  mpc->add_option("--json", o->json_path, "Also write the statistics as JSON to FILE");
  mpc->add_flag("--horizon-sweep", o->sweep, "Run N = 10, 20, 40, 80 and print one row each");
  mpc->add_flag("--no-warm-start", o->no_warm_start, "Do not use the previous solution's active set");
  mpc->add_option("--controller", o->controller,
                  "ibvs_mpc: the set above. ibvs_ltv_mpc: the LTV MPC's set, 2 cases (lateral moves at eta 0.5, a "
                  "close approach at eta 1.5 with the image bounds active) x K seeds (default 5) x S ticks "
                  "(default 300) of the controller in closed loop, N = 20 unless --horizon; each tick's QP "
                  "re-solved and timed alone (qp) beside the whole tick (tick). --terminal, --horizon-sweep and "
                  "--no-warm-start are ibvs_mpc's only")
      ->check(CLI::IsMember({"ibvs_mpc", "ibvs_ltv_mpc"}))
      ->capture_default_str();

  mpc->callback([=, &rc] {
    if (o->controller == "ibvs_ltv_mpc") {
      for (const char* flag : {"--terminal", "--horizon-sweep", "--no-warm-start"}) {
        if (mpc->count(flag) > 0) {
          std::fprintf(stderr, "error: %s: not an option of --controller ibvs_ltv_mpc\n", flag);
          rc = 2;
          return;
        }
      }
      servobench::client::LtvMpcBenchConfig ltv;
      if (mpc->count("--horizon") > 0) ltv.horizon = o->config.horizon;
      if (mpc->count("--seeds") > 0) ltv.seeds = o->config.seeds;
      if (mpc->count("--steps") > 0) ltv.steps = o->config.steps;
      ltv.repeat = o->config.repeat;
      rc = RunBenchLtvMpc(ltv, o->json_path);
      return;
    }
    o->config.warm_start = !o->no_warm_start;
    rc = RunBenchMpc(o->config, o->terminal, o->sweep, o->json_path);
  });
  return bench;
}

// `identify`: thrust mapping, inertia, rotor lag, drag from a flight log.
void AddIdentifyCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::IdentifyCommandOptions identify_options;
    std::vector<double> prior_inertia;
  };
  const auto o = std::make_shared<Options>();
  auto* identify = app.add_subcommand(
      "identify",
      "Identify the thrust mapping, diagonal inertia, rotor time constant, yaw moment coefficient and linear drag\n"
      "from a flight log (Ceres; residuals on the specific force (6a) and the angular acceleration (6c)).\n"
      "Prints each parameter with its standard deviation, whether the log identifies it (else its prior is kept),\n"
      "and the fit on the held-out last part of the log. -o writes a model file a scenario accepts as a vehicle's\n"
      "controller.model (inline or `model: MODEL.yaml`). Exit 0 identified, 2 bad input or no excitation.\n"
      "Example: servobench run scenarios/identify_excitation.yaml --log flights/excitation.csv\n"
      "         servobench identify flights/excitation.csv --mass-kg 1.73 -o flights/model.yaml");
  identify->add_option("log", o->identify_options.log, "Flight log: servobench CSV (docs/identification.md) or PX4 .ulg")
      ->required()
      ->check(CLI::ExistingFile);
  identify->add_option("--mass-kg", o->identify_options.mass_kg, "The vehicle's mass (kg), weighed: it is not identified")
      ->required();
  identify->add_option("--geometry", o->identify_options.geometry,
                       "YAML with the rotor geometry (top level or under rotors:): layout x|plus + arm_length_m, or\n"
                       "list: [{position_m: [x, y, z], spin: cw|ccw} x 4] (body FLU, m); yaw_moment_per_thrust_m.\n"
                       "Default: a .ulg's CA_ROTOR* parameters (log export writes them as FILE.geometry.yaml), else\n"
                       "x, 0.25 m, 0.016 m")
      ->check(CLI::ExistingFile);
  identify->add_option("-o,--output", o->identify_options.model, "Write the identified model YAML to FILE");
  identify->add_option("--json", o->identify_options.json, "Write the same as JSON to FILE");
  identify->add_option("--prior-inertia", o->prior_inertia,
                       "Ixx,Iyy,Izz (kg m^2): start of the fit and the value kept when the log does not identify "
                       "it (default 0.04,0.04,0.1, the paper's Sec. IV-B guess)")
      ->expected(3)
      ->delimiter(',');
  identify->add_option("--actuator", o->identify_options.actuator,
                       "Actuator signal: auto (rotor_cmd_n, else motor_u, else wrench_cmd), rotor_cmd_n, motor_u, "
                       "wrench_cmd")
      ->capture_default_str();
  identify->add_option("--validation-fraction", o->identify_options.validation_fraction,
                       "Last part of the log held out for validation")
      ->check(CLI::Range(0.0, 0.5))
      ->capture_default_str();
  identify->add_option("--window", o->identify_options.windows,
                       "Fit only T0:T1 (seconds of the log's t_s; repeatable). Default: the airborne part, from the\n"
                       "log's on_ground column (PX4 vehicle_land_detected) or, without it, from the actuator command\n"
                       "(on the ground below 60% of the flight's median); the report lists the intervals used")
      ->type_name("T0:T1");
  identify->add_option("--motor-lag", o->identify_options.motor_lag,
                       "Also fit the motor model (estimation/motor_fit.h): spin-up and spin-down time constants\n"
                       "and the thrust curve, with the lag on thrust or rotor speed (Gazebo: speed); none: skip")
      ->check(CLI::IsMember({"none", "thrust", "speed"}))
      ->capture_default_str();
  identify->add_flag("--quiet,-q", o->identify_options.quiet, "Do not print the table");
  identify->callback([=, &rc] {
    if (!o->prior_inertia.empty()) {
      o->identify_options.prior_inertia_kgm2 = Eigen::Vector3d(o->prior_inertia[0], o->prior_inertia[1], o->prior_inertia[2]);
    }
    rc = servobench::client::IdentifyCommand(o->identify_options);
  });
}

// `log params`: pyulog's ulog_params.
void AddLogParamsCommand(CLI::App& log, servobench::client::LogParamsOptions& o, int& rc) {
  auto* params = log.add_subcommand(
      "params",
      "The parameters of a ULog, as pyulog's `ulog_params` prints them. csv (default): one line per parameter,\n"
      "sorted by name: NAME,initial value, then each value it was changed to in flight (--initial: not those);\n"
      "--timestamps adds a line 'timestamp,0,t1_us,...' under each. octave: '# name NAME' and '# type: scalar'\n"
      "or a 1 x N matrix. qgc: a QGroundControl parameter file (1, 1, NAME, value, 9 float | 6 int; tabs).\n"
      "--default system|current_setup prints the defaults the log carries instead (implies --initial).\n"
      "Example: servobench log params flight.ulg --format qgc --output flight.params");
  params->add_option("file", o.log.file, "ULog file (.ulg)")->required()->check(CLI::ExistingFile);
  params->add_option("--format,-f", o.format, "csv | octave | qgc (default csv)")
      ->check(CLI::IsMember({"csv", "octave", "qgc"}));
  params->add_option("--delimiter,-l", o.delimiter, "csv delimiter (default ,)");
  params->add_flag("--initial,-i", o.initial, "Only the initial values, not the in-flight changes");
  params->add_flag("--timestamps,-t", o.timestamps, "csv: under each parameter, the times (us) of its changes");
  params->add_option("--default,-d", o.defaults, "system | current_setup: the log's default values instead")
      ->check(CLI::IsMember({"system", "current_setup"}));
  params->add_option("--output,-o", o.output, "Write to this file instead of stdout");
  params->add_flag("--allow-truncated", o.log.allow_truncated, "Read a cut log up to the cut");
  params->callback([&o, &rc] { rc = servobench::client::LogParamsCommand(o); });
}

// `log info|messages|params|export`: PX4 ULog flight logs (client/log_command.h).
void AddLogCommands(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::LogInfoOptions log_info_options;
    servobench::client::LogExportOptions log_export_options;
    servobench::client::LogParamsOptions log_params_options;
    double export_rate_hz = 100.0;
  };
  const auto o = std::make_shared<Options>();
  auto* log = app.add_subcommand("log", "PX4 ULog flight logs: show what a .ulg holds, or convert it to servobench's "
                                        "flight-log CSV for `servobench identify`");
  log->require_subcommand(1);
  auto* log_info = log->add_subcommand(
      "info",
      "What a ULog holds, printed exactly as pyulog's `ulog_info`: logging start time and duration, dropouts, the\n"
      "info messages, the info-multiple counts, and per topic instance its multi id, message size in bytes, number\n"
      "of data points and total bytes. Exit 2 when the file is not a readable ULog (the message names the offset).\n"
      "Example: servobench log info flight.ulg --json > flight_info.json");
  log_info->add_option("file", o->log_info_options.file, "ULog file (.ulg)")->required()->check(CLI::ExistingFile);
  log_info->add_flag("--json", o->log_info_options.json,
                     "Print JSON instead: the same content plus msg ids, first/last timestamps, flags, logged messages");
  log_info->add_flag("--allow-truncated", o->log_info_options.allow_truncated,
                     "A log cut inside its last message (power loss) is read up to the cut instead of rejected");
  log_info->add_flag("--verbose,-v", o->log_info_options.verbose,
                     "pyulog's -v: also the perf_* info messages, and every info-multiple key with all its values");
  auto* message_option = log_info->add_option(
      "--message,-m", o->log_info_options.message,
      "pyulog's -m: print the values of one info-multiple key (e.g. boot_console_output), message by message");
  log_info->add_flag("--newline,-n", o->log_info_options.newline, "With --message: one value per line (pyulog's -n)")
      ->needs(message_option);
  log_info->callback([=, &rc] { rc = servobench::client::LogInfoCommand(o->log_info_options); });
  auto* log_messages = log->add_subcommand(
      "messages", "The logged text messages ('L') and tagged logged messages ('C') in log order, as pyulog's\n"
                  "`ulog_messages` prints them: h:mm:ss LEVEL: text (PX4 events not decoded)");
  log_messages->add_option("file", o->log_info_options.file, "ULog file (.ulg)")->required()->check(CLI::ExistingFile);
  log_messages->add_flag("--allow-truncated", o->log_info_options.allow_truncated, "Read a cut log up to the cut");
  log_messages->callback([=, &rc] { rc = servobench::client::LogMessagesCommand(o->log_info_options); });

  AddLogParamsCommand(*log, o->log_params_options, rc);

  auto* log_export = log->add_subcommand(
      "export",
      "Convert a PX4 ULog into servobench's flight-log CSV (the input of `servobench identify`).\n"
      "Signals and default topics (the first one present is used; --mapping overrides, see docs/identification.md):\n"
      "  angular velocity  vehicle_angular_velocity.xyz | sensor_combined.gyro_rad\n"
      "  specific force    sensor_combined.accelerometer_m_s2 | vehicle_acceleration.xyz\n"
      "  attitude          vehicle_attitude.q\n"
      "  velocity          vehicle_local_position.vx/vy/vz (optional), position .x/y/z (optional)\n"
      "  motors            actuator_motors.control[0..3] | actuator_outputs.output[0..3] (PWM, scaled to [0, 1] with\n"
      "                    the log's PWM_MAIN_MIN/MAX parameters) -> motor<i>_u\n"
      "  thrust, torque    vehicle_thrust/torque_setpoint | actuator_controls_0, only with thrust_n_per_unit and\n"
      "                    torque_nm_per_unit in the mapping (PX4 logs them normalised)\n"
      "  ground contact    vehicle_land_detected.landed/ground_contact/maybe_landed -> on_ground (optional; identify\n"
      "                    then uses only the airborne part)\n"
      "Frames: PX4 is NED world / FRD body, servobench z-up: both turn by pi about x (world NWU, body FLU):\n"
      "vectors (x, y, z) -> (x, -y, -z), quaternion (w, x, y, z) -> (w, x, -y, -z); hover reads f_z = +9.81.\n"
      "Rotors: servobench's order is PX4's quad-x order (front-right, rear-left, front-left, rear-right), so\n"
      "motor_order defaults to the identity; set it in the mapping for other airframes.\n"
      "Resampling onto t = t0 + k / R over the interval where every used topic has data: linear for vectors,\n"
      "slerp for the attitude, zero-order hold for commands; ticks inside a data gap (> max_gap_s) or with a\n"
      "command older than max_hold_s are dropped. t_s starts at 0 (the log time of t0 is printed).\n"
      "Example: servobench log export flight.ulg --csv flight.csv --rate-hz 200");
  log_export->add_option("file", o->log_export_options.file, "ULog file (.ulg)")->required()->check(CLI::ExistingFile);
  log_export->add_option("--csv", o->log_export_options.csv, "Flight-log CSV to write")->required();
  log_export->add_option("--mapping", o->log_export_options.mapping,
                         "YAML mapping over the defaults: per signal {topic, multi_id, fields, scale}, motors.kind "
                         "normalized|pwm, motor_order, pwm_min_us/pwm_max_us, thrust_n_per_unit, torque_nm_per_unit, "
                         "rate_hz, max_gap_s, max_hold_s")
      ->check(CLI::ExistingFile);
  auto* export_rate_option = log_export->add_option("--rate-hz", o->export_rate_hz,
                                                    "Output rate (default 100 Hz, the control tick, or the mapping's)")
                                 ->check(CLI::Range(0.001, 10000.0));
  log_export->add_flag("--allow-truncated", o->log_export_options.allow_truncated, "Read a cut log up to the cut");
  log_export->add_flag("--quiet,-q", o->log_export_options.quiet, "No summary, no progress");
  log_export->callback([=, &rc] {
    if (export_rate_option->count() > 0) o->log_export_options.rate_hz = o->export_rate_hz;
    rc = servobench::client::LogExportCommand(o->log_export_options);
  });
}

#ifdef SERVOBENCH_HAVE_SERVER
// `--plugin LIB.so` (repeatable) of the commands that read a scenario.
void AddPluginOption(CLI::App* command, std::vector<std::filesystem::path>& plugins) {
  command->add_option("--plugin", plugins,
                      "Load controller types from a plugin (a .so built against this servobench's headers) before "
                      "the scenario is read; repeatable. A scenario then names a type as controller: {type: NAME, "
                      "params: {...}}. `servobench controllers --plugin LIB.so` lists the types; docs/controllers.md")
      ->type_name("LIB.so")
      ->allow_extra_args(false);
}

// `controllers`: the controller types a scenario can name.
void AddControllersCommand(CLI::App& app, int& rc) {
  const auto plugins = std::make_shared<std::vector<std::filesystem::path>>();
  auto* controllers = app.add_subcommand(
      "controllers",
      "List the controller types a scenario can name (controller: {type: NAME}): the built-ins, those of the\n"
      "plugins given with --plugin, and `remote`, with the command level each outputs and a one-line summary.\n"
      "Writing a controller: docs/controllers.md.\n"
      "Example: servobench controllers --plugin build/examples/plugin_ibvs_pd/libservobench_ibvs_pd.so");
  AddPluginOption(controllers, *plugins);
  controllers->callback([plugins, &rc] {
    if (const servobench::Status loaded = servobench::client::LoadPlugins(*plugins); !loaded) {
      std::fprintf(stderr, "error: %s\n", loaded.error().message.c_str());
      rc = 2;
      return;
    }
    std::printf("%s", servobench::client::FormatControllerTypes().c_str());
  });
}

// `schema`: the field tables of scenario, Monte Carlo, model and suite files.
int SchemaCommand(const std::string& block_name, const std::string& update) {
  namespace schema = servobench::server::schema;
  if (!update.empty()) {
    const std::optional<std::string> text = servobench::server::ReadTextFile(update);
    if (!text) {
      std::fprintf(stderr, "error: --update: cannot read '%s'\n", update.c_str());
      return 2;
    }
    const servobench::Result<std::string> updated = schema::UpdateSchemaSections(*text);
    if (!updated) {
      std::fprintf(stderr, "error: %s: %s\n", update.c_str(), updated.error().message.c_str());
      return 2;
    }
    if (*updated == *text) return 0;
    std::ofstream out(update, std::ios::binary);
    out << *updated;
    if (!out) {
      std::fprintf(stderr, "error: --update: cannot write '%s'\n", update.c_str());
      return 1;
    }
    std::fprintf(stderr, "updated the schema tables of %s\n", update.c_str());
    return 0;
  }
  if (block_name.empty()) {
    std::printf("%s", schema::SchemaMarkdown().c_str());
    return 0;
  }
  const schema::Block* block = schema::FindBlock(block_name);
  if (block == nullptr) {
    std::string names;
    for (const auto* list : {&schema::SchemaBlocks(), &schema::SuiteBlocks()})
      for (const schema::Block* b : *list) names += (names.empty() ? "" : ", ") + std::string(b->name);
    std::fprintf(stderr, "error: --block: unknown block '%s'; blocks: %s\n", block_name.c_str(), names.c_str());
    return 2;
  }
  std::printf("%s", schema::BlockMarkdown(*block).c_str());
  return 0;
}

void AddSchemaCommand(CLI::App& app, int& rc) {
  struct Options {
    std::string block;
    std::string update;
  };
  const auto o = std::make_shared<Options>();
  auto* schema = app.add_subcommand(
      "schema",
      "Print the keys of every map of a scenario, its montecarlo/variants sections, a model file and a suite file\n"
      "as Markdown tables: key, type, unit, default, accepted range or values, meaning. These tables are the ones\n"
      "the loader reads against (an unknown key, a value out of range are errors that quote them), and the ones\n"
      "scenarios/README.md and docs/suite.md show between <!-- schema:NAME --> markers.\n"
      "Example: servobench schema --block vehicles[i].camera\n"
      "         servobench schema --update scenarios/README.md   (after changing a table)");
  schema->add_option("--block", o->block, "Print one block's table only (its name as in the headings)");
  schema->add_option("--update", o->update, "Rewrite the marked tables of this Markdown file instead of printing")
      ->check(CLI::ExistingFile);
  schema->callback([o, &rc] { rc = SchemaCommand(o->block, o->update); });
}

// `run`: fly a scenario in-process.
void AddRunCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::RunCommandOptions run_options;
    std::uint64_t seed = 0;
    int run_threads = 0;
    int trial = 0;
  };
  const auto o = std::make_shared<Options>();
  auto* run = app.add_subcommand(
      "run",
      "Fly a scenario in-process: every vehicle's camera, IBVS law, MPC (or PID) and Bullet physics, tick by tick.\n"
      "Prints per vehicle and per mission segment: status, settle time, steady-state image error, max tilt and the\n"
      "MPC solve times. Exit 0 when the run completed (a vehicle that failed is a result), 2 on bad input.\n"
      "Example: servobench run scenarios/paper_sim.yaml --json out.json --plots plots/\n"
      "Scenario schema: scenarios/README.md");
  run->add_option("scenario", o->run_options.scenario, "Scenario YAML file")->required()->check(CLI::ExistingFile);
  run->add_option("--json", o->run_options.json, "Write the metrics (the result contract, docs/architecture.md) as JSON to FILE");
  run->add_option("--csv", o->run_options.csv_dir, "Write the time series, one CSV per vehicle, into DIR");
  run->add_option("--plots", o->run_options.plots_dir,
                  "Write PNG plots into DIR: feature errors, velocity vs reference, image-plane tracks, path");
  run->add_option("--video", o->run_options.video_dir,
                  "Write one camera video per vehicle into DIR (MP4 via FFmpeg, else MJPG AVI): the rendered frames "
                  "(camera.render) or a synthetic view of the projected points, with detected corners, goals, error "
                  "vectors, time, segment and status");
  run->add_option("--video-rate", o->run_options.video_rate_hz,
                  "Video frames per simulated second (default 25; the video plays in real time)")
      ->check(CLI::Range(1e-3, 1000.0));
  run->add_option("--video-scale", o->run_options.video_scale, "Video size relative to the camera image, (0, 1] (default 1)")
      ->check(CLI::Range(1e-3, 1.0));
  run->add_option("--log", o->run_options.log,
                  "Write the flight log CSV (docs/identification.md) to FILE; with several vehicles FILE_<vehicle>.csv");
  auto* seed_option = run->add_option("--seed", o->seed, "Override the scenario's seed (noise, dropout)");
  auto* threads_option = run->add_option("--threads", o->run_threads,
                                         "Worker threads for perception and control (0: automatic, one per 16 vehicles up to the cores; default: the "
                                         "scenario's). Results do not depend on it")
                             ->check(CLI::Range(0, 256));
  run->add_flag("--quiet,-q", o->run_options.quiet, "Do not print the table");
  auto* trial_option = run->add_option("--trial", o->trial,
                                       "Run trial I of the scenario's montecarlo section exactly as `servobench mc` "
                                       "ran it (the same seed and sampled values, either design), with full outputs")
                           ->check(CLI::Range(0, 100000000));
  run->add_option("--variant", o->run_options.variant, "With --trial: the variant (default: the first)");
  AddPluginOption(run, o->run_options.plugins);
  run->callback([=, &rc] {
    if (trial_option->count() > 0) o->run_options.trial = o->trial;
    if (seed_option->count() > 0) o->run_options.seed = o->seed;
    if (threads_option->count() > 0) o->run_options.threads = o->run_threads;
    rc = servobench::client::RunScenarioCommand(o->run_options);
  });
}

// `mc`: Monte Carlo robustness, in parallel.
void AddMcCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::McCommandOptions mc_options;
    int mc_trials = 0;
  };
  const auto o = std::make_shared<Options>();
  auto* mc = app.add_subcommand(
      "mc",
      "Monte Carlo robustness: every trial of the scenario's montecarlo section for every variant, in parallel.\n"
      "Trial i is the same for every variant (paired comparison). Design random: trial i uses seed base_seed + i\n"
      "for every draw. Design sobol_saltelli: its sampled values are its point of the Saltelli design (scrambled\n"
      "Sobol' points, matrices A, B, AB_j) and its noise seed is base_seed + 2 s (+ 1 in matrix B) for its base\n"
      "sample s, so the trials of one base sample share their noise. Any trial can be replayed alone:\n"
      "servobench run SCENARIO --trial i [--variant NAME]. Results do not depend on --jobs. Prints per variant the success rate with its 95% interval, p5/p50/p95 of settle time, steady-state\n"
      "error, max tilt and solve times, the failures by status, the 5 worst trials, paired comparisons, and\n"
      "which sampled field explains each metric (design random: correlation ratio; sobol_saltelli: Sobol' indices).\n"
      "Example: servobench mc scenarios/mc_robustness.yaml --trials 200 --jobs 2 --json mc.json --plots mc/");
  mc->add_option("scenario", o->mc_options.scenario, "Scenario YAML with a montecarlo section")
      ->required()
      ->check(CLI::ExistingFile);
  auto* mc_trials_option = mc->add_option("--trials", o->mc_trials, "Number of trials (default: the scenario's)")
                               ->check(CLI::Range(1, 10000000));
  mc->add_option("--jobs", o->mc_options.jobs, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024))->capture_default_str();
  mc->add_option("--json", o->mc_options.json, "Write the summary JSON to FILE");
  mc->add_option("--csv", o->mc_options.csv, "Write one row per trial and variant (with the sampled values) to FILE");
  mc->add_option("--sensitivity-csv", o->mc_options.sensitivity_csv,
                 "Write the sensitivity indices (one row per variant, metric and sampled field) to FILE");
  mc->add_option("--plots", o->mc_options.plots_dir,
                 "Write box plots, success rates, sensitivity bars and scatter plots into DIR");
  mc->add_flag("--quiet,-q", o->mc_options.quiet, "Do not print the summary");
  AddPluginOption(mc, o->mc_options.plugins);
  mc->callback([=, &rc] {
    if (mc_trials_option->count() > 0) o->mc_options.trials = o->mc_trials;
    rc = servobench::client::McCommand(o->mc_options);
  });
}

// `--token-file FILE` of the service commands: the token is the file's first
// line; no file, no token (token unchanged). False, with the error printed,
// when the file cannot be read.
bool ReadTokenFile(const std::string& file, std::string* token) {
  if (file.empty()) return true;
  std::optional<std::string> line = servobench::server::ReadFirstLine(file);
  if (!line) {
    std::fprintf(stderr, "error: --token-file: cannot read '%s'\n", file.c_str());
    return false;
  }
  *token = std::move(*line);
  return true;
}

// `suite`: a standard set of scenarios flown with each controller, one table.
void AddSuiteCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::SuiteCommandOptions suite_options;
    std::string token_file;
    int trials = 0;
  };
  const auto o = std::make_shared<Options>();
  auto* suite = app.add_subcommand(
      "suite",
      "Fly a standard set of scenarios with each controller and print one table: per scenario and controller the\n"
      "success rate, settle time p50 (s), steady-state error p50 (px), max tilt (deg) and solve time p99 (us).\n"
      "Every quadrotor vehicle of every scenario flies the controller (controller.type = TYPE, controller.params =\n"
      "PARAMS; its other controller keys stay); a Monte Carlo scenario keeps its montecarlo: trials and drops its\n"
      "variants:. A scenario with kinematic vehicles only is flown once, as controller \"(kinematic)\".\n"
      "Cells: a run counts converged vehicles / vehicles, settle and steady are p50 over the segments, max tilt and\n"
      "solve p99 the max over the vehicles; a Monte Carlo counts successful trials / trials [95% Wilson interval]\n"
      "and every other cell is the p50 over the trials that `servobench mc` prints.\n"
      "Suite file (YAML; paths relative to it; default scenarios/suites/default.yaml):\n"
      "  name: NAME                       (default: the file stem)\n"
      "  description: TEXT\n"
      "  controllers: [ibvs_mpc, \"ibvs_pd:{gain: 0.8}\", {type: T, params: {...}}]   (when no --controller)\n"
      "  scenarios: [../paper_sim.yaml, {file: ../mc_robustness.yaml, trials: 200, name: mc}]\n"
      "With --server each (scenario, controller) is a job on the server (kind run or montecarlo): results are\n"
      "stored there (servobench results list|compare); the job ids are in the table. Progress on stderr.\n"
      "A plugin's type needs --plugin LIB.so here (and, with --server, the plugin in the server's --plugin-dir).\n"
      "Exit 0 when everything ran, 2 bad input (all errors printed before anything flies), 1 a job failed or\n"
      "--json cannot be written, 3 connection problem. Details: docs/suite.md\n"
      "Example: servobench suite --controller ibvs_mpc --controller ibvs_pid --trials 50 --json suite.json");
  suite->add_option("suite", o->suite_options.suite, "Suite YAML file (default: scenarios/suites/default.yaml)")
      ->check(CLI::ExistingFile);
  suite->add_option("--controller", o->suite_options.controllers,
                    "TYPE[:PARAMS]: a controller type (servobench's registry) and optional params as a YAML flow "
                    "map, e.g. ibvs_pd:{gain: 0.8}; repeatable (default: the suite file's controllers)")
      ->type_name("TYPE[:PARAMS]")
      ->allow_extra_args(false);
  suite->add_option("--server", o->suite_options.server, "HOST:PORT of a servobench-server (default: in-process)");
  suite->add_option("--token-file", o->token_file, "File whose first line is the server's token");
  auto* trials_option = suite->add_option("--trials", o->trials, "Trials of every Monte Carlo scenario (default: the suite's, else the scenario's)")
                            ->check(CLI::Range(1, 10000000));
  suite->add_option("--jobs", o->suite_options.jobs, "Monte Carlo worker threads in-process (0: all cores)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  suite->add_option("--json", o->suite_options.json,
                    "Write the table as JSON to FILE: per controller and scenario the printed cells and the numbers "
                    "(vehicles or trials, successes, Wilson bounds, p50s, job ids)");
  suite->add_flag("--quiet,-q", o->suite_options.quiet, "No progress on stderr (the table is still printed)");
  AddPluginOption(suite, o->suite_options.plugins);
  suite->callback([=, &rc] {
    if (trials_option->count() > 0) o->suite_options.trials = o->trials;
    if (!ReadTokenFile(o->token_file, &o->suite_options.token)) {
      rc = 2;
      return;
    }
    rc = servobench::client::SuiteCommand(o->suite_options);
  });
}

// `submit`, `status`, `cancel`, `result`, `results`: the service (server/PROTOCOL.md).
void AddServiceCommands(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::SubmitCommandOptions submit_options;
    std::string token_file;
    std::uint64_t submit_seed = 0;
    int submit_trials = 0;
    servobench::client::JobCommandOptions job_options;
    servobench::client::ResultsCommandOptions results_options;
  };
  const auto o = std::make_shared<Options>();
  auto read_token = [o](std::string* token) { return ReadTokenFile(o->token_file, token); };
  auto* submit = app.add_subcommand(
      "submit",
      "Run a scenario on a servobench-server and print the same table and metrics JSON as `servobench run`.\n"
      "Progress is shown on stderr; Ctrl-C cancels the remote job. Without --server it runs in-process.\n"
      "The scenario is checked here first; model files it names (controller.model: FILE) are read here and\n"
      "sent inline, since the server opens no file a client names. A scenario naming a plugin's controller type\n"
      "needs the plugin here too (--plugin, for that check) and in the server's --plugin-dir.\n"
      "Example: servobench submit scenarios/paper_sim.yaml --server 127.0.0.1:7878 --json out.json");
  submit->add_option("scenario", o->submit_options.scenario, "Scenario YAML file")->required()->check(CLI::ExistingFile);
  submit->add_option("--server", o->submit_options.server, "HOST:PORT of a servobench-server (default: in-process)");
  submit->add_option("--json", o->submit_options.json, "Write the metrics JSON to FILE");
  submit->add_flag("--detach", o->submit_options.detach,
                   "Print the job id and return at once; the job keeps running when this client goes away");
  auto* submit_seed_option = submit->add_option("--seed", o->submit_seed, "Override the scenario's seed");
  submit->add_option("--token-file", o->token_file, "File whose first line is the server's token");
  submit->add_flag("--quiet,-q", o->submit_options.quiet, "Do not print the table");
  submit->add_flag("--mc", o->submit_options.montecarlo,
                   "Submit as kind montecarlo: the scenario's trials and variants (see `servobench mc`)");
  auto* submit_trials_option =
      submit->add_option("--trials", o->submit_trials, "With --mc: number of trials")->check(CLI::Range(1, 10000000));
  AddPluginOption(submit, o->submit_options.plugins);
  submit->callback([=, &rc] {
    if (submit_seed_option->count() > 0) o->submit_options.seed = o->submit_seed;
    if (submit_trials_option->count() > 0) o->submit_options.trials = o->submit_trials;
    if (o->submit_options.server.empty() && o->submit_options.montecarlo) {
      servobench::client::McCommandOptions local;
      local.scenario = o->submit_options.scenario;
      local.json = o->submit_options.json;
      local.trials = o->submit_options.trials;
      local.quiet = o->submit_options.quiet;
      local.plugins = o->submit_options.plugins;
      rc = servobench::client::McCommand(local);
      return;
    }
    if (o->submit_options.server.empty()) {
      if (o->submit_options.detach) {
        std::fprintf(stderr, "error: --detach needs --server (an in-process run ends with this process)\n");
        rc = 2;
        return;
      }
      servobench::client::RunCommandOptions local;
      local.scenario = o->submit_options.scenario;
      local.json = o->submit_options.json;
      local.seed = o->submit_options.seed;
      local.quiet = o->submit_options.quiet;
      local.plugins = o->submit_options.plugins;
      rc = servobench::client::RunScenarioCommand(local);
      return;
    }
    if (!read_token(&o->submit_options.token)) {
      rc = 2;
      return;
    }
    rc = servobench::client::SubmitCommand(o->submit_options);
  });

  auto add_job_command = [&](const char* name, const char* help, int (*fn)(const servobench::client::JobCommandOptions&)) {
    auto* cmd = app.add_subcommand(name, help);
    cmd->add_option("job", o->job_options.job_id, "Job id (as `submit` printed it)")->required();
    cmd->add_option("--server", o->job_options.server, "HOST:PORT of the servobench-server")->required();
    cmd->add_option("--token-file", o->token_file, "File whose first line is the server's token");
    if (std::string(name) == "result") cmd->add_option("--json", o->job_options.json, "Write the metrics JSON to FILE");
    cmd->callback([=, &rc] {
      if (!read_token(&o->job_options.token)) {
        rc = 2;
        return;
      }
      rc = fn(o->job_options);
    });
  };
  add_job_command("status", "State and progress of a job on a server", servobench::client::StatusCommand);
  add_job_command("cancel", "Cancel a queued or running job on a server", servobench::client::CancelCommand);
  add_job_command("result", "The stored result of a job (works after reconnects and server restarts)",
                  servobench::client::ResultCommand);

  auto* results = app.add_subcommand(
      "results",
      "Stored results on a server: list, show ID, compare ID ID, resubmit ID.\n"
      "resubmit runs a stored job (any state) again as a new job: its stored scenario text, kind and options\n"
      "(seed, trials), so a finished run gives the same metrics. It is followed like `submit` (progress on\n"
      "stderr, the table, --json FILE; Ctrl-C cancels it) unless --detach, which prints the new id and returns.\n"
      "Example: servobench results resubmit j-000001-5f3a9c1e --server 127.0.0.1:7878 --json rerun.json");
  results->add_option("action", o->results_options.action, "list | show | compare | resubmit")
      ->required()
      ->check(CLI::IsMember({"list", "show", "compare", "resubmit"}));
  results->add_option("jobs", o->results_options.job_ids, "Job id(s): one for show and resubmit, two for compare");
  results->add_option("--server", o->results_options.server, "HOST:PORT of the servobench-server")->required();
  results->add_option("--limit", o->results_options.limit, "list: newest N jobs")->check(CLI::Range(1, 1000))->capture_default_str();
  results->add_option("--token-file", o->token_file, "File whose first line is the server's token");
  auto* results_detach = results->add_flag("--detach", o->results_options.detach,
                                           "resubmit: print the new job id and return; the job keeps running");
  auto* results_json = results->add_option("--json", o->results_options.json, "resubmit: write the metrics JSON to FILE");
  auto* results_quiet = results->add_flag("--quiet,-q", o->results_options.quiet, "resubmit: do not print the table");
  results->callback([=, &rc] {
    const std::string& action = o->results_options.action;
    if (action != "resubmit" && results_detach->count() + results_json->count() + results_quiet->count() > 0) {
      std::fprintf(stderr, "error: results %s: --detach, --json and --quiet are options of results resubmit\n",
                   action.c_str());
      rc = 2;
      return;
    }
    const std::size_t want = action == "show" || action == "resubmit" ? 1 : action == "compare" ? 2 : 0;
    if (o->results_options.job_ids.size() != want) {
      std::fprintf(stderr, "error: results %s: needs %zu job id(s), got %zu\n", o->results_options.action.c_str(), want,
                   o->results_options.job_ids.size());
      rc = 2;
      return;
    }
    if (!read_token(&o->results_options.token)) {
      rc = 2;
      return;
    }
    rc = servobench::client::ResultsCommand(o->results_options);
  });
}

// `fly`: the scenario's remote vehicles driven from here (client/fly.h).
void AddFlyCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::FlyCommandOptions fly;
    std::string token_file;
    std::uint64_t seed = 0;
    int trials = 0;
    std::vector<std::filesystem::path> plugins;
  };
  const auto o = std::make_shared<Options>();
  auto* fly = app.add_subcommand(
      "fly",
      "Fly a scenario on a servobench-server with its remote vehicles driven by a controller running here.\n"
      "A vehicle is remote when the scenario gives it `controller: {type: remote, command: LEVEL}` (LEVEL: wrench,\n"
      "rotor_thrusts, attitude_thrust, velocity; the attitude_thrust and velocity levels are tracked by the\n"
      "server's inner loop, `inner_loop: mpc|pid`). The server simulates; at every control tick it sends each\n"
      "remote vehicle's observation (features, goal, state estimate) and waits for the commands (lockstep), so\n"
      "the flight does not depend on the network or on this computer's speed. --controller names the controller\n"
      "type (a built-in: ibvs_ltv_mpc, ibvs_mpc, ibvs_mpc_offset_free, ibvs_pid, or a plugin's with --plugin LIB.so); it is\n"
      "created per vehicle with --params and\n"
      "the vehicle's controller options of the scenario (ibvs, mpc, pid, limits), exactly as `servobench run`\n"
      "would create it, and its command level must be the scenario's `command`. The result is printed and\n"
      "written like `servobench submit` (a Monte Carlo job with --mc: every trial in turn).\n"
      "Numbers cross the wire exactly: ibvs_mpc flown remotely gives the metrics of ibvs_mpc in-process, but for\n"
      "the controller's own diagnostics (solver block, features_lost_steps) and `controller: remote`.\n"
      "Example (paper_sim with its vehicle's `type: ibvs_mpc` made `type: remote` + `command: wrench`):\n"
      "  sed 's/      type: ibvs_mpc/      type: remote\\n      command: wrench/' scenarios/paper_sim.yaml > remote.yaml\n"
      "  servobench-server & servobench fly remote.yaml --server 127.0.0.1:7878 --controller ibvs_mpc\n"
      "Protocol and faults: server/PROTOCOL.md (remote controllers), docs/service.md.\n"
      "Exit 0 the job finished (failed vehicles are results), 1 it did not, 2 bad input, 3 connection, 130 Ctrl-C.");
  fly->add_option("scenario", o->fly.scenario, "Scenario YAML file with remote vehicles")
      ->required()
      ->check(CLI::ExistingFile);
  fly->add_option("--server", o->fly.remote.server, "HOST:PORT of the servobench-server")->required();
  fly->add_option("--controller", o->fly.controller,
                  "Controller type that drives every remote vehicle (ibvs_ltv_mpc, ibvs_mpc, ibvs_mpc_offset_free, ibvs_pid, or a "
                  "plugin's type)")
      ->required();
  AddPluginOption(fly, o->plugins);
  fly->add_option("--params", o->fly.params_yaml,
                  "The type's params as a YAML map, e.g. '{gain: 0.5}' (what a scenario's controller.params holds)");
  fly->add_option("--token-file", o->token_file, "File whose first line is the server's token");
  fly->add_option("--json", o->fly.json, "Write the result metrics JSON to FILE");
  auto* seed_option = fly->add_option("--seed", o->seed, "Override the scenario's seed");
  fly->add_flag("--mc", o->fly.remote.montecarlo,
                "Fly the scenario's montecarlo section: every trial of every variant, one after another");
  auto* trials_option = fly->add_option("--trials", o->trials, "With --mc: number of trials")->check(CLI::Range(1, 10000000));
  fly->add_flag("--quiet,-q", o->fly.quiet, "Do not print the table or progress");
  fly->callback([=, &rc] {
    if (seed_option->count() > 0) o->fly.remote.seed = o->seed;
    if (trials_option->count() > 0) o->fly.remote.trials = o->trials;
    if (!ReadTokenFile(o->token_file, &o->fly.remote.token)) {
      rc = 2;
      return;
    }
    if (const servobench::Status loaded = servobench::client::LoadPlugins(o->plugins); !loaded) {
      std::fprintf(stderr, "error: %s\n", loaded.error().message.c_str());
      rc = 2;
      return;
    }
    rc = servobench::client::FlyCommand(o->fly);
  });
}

// `bench run`: the realtime factor of a whole scenario.
void AddBenchRunCommand(CLI::App* bench, int& rc) {
  struct Options {
    servobench::client::BenchRunOptions bench_run_options;
    int bench_threads = 0;
  };
  const auto o = std::make_shared<Options>();
  auto* bench_run = bench->add_subcommand(
      "run",
      "Realtime factor of a whole scenario (physics, camera, perception, control, recording; no output files): the "
      "loop runs R times with the same seed and the fastest and median wall times are reported. Pin it for stable "
      "numbers: taskset -c 0 servobench bench run scenarios/paper_sim.yaml --threads 1");
  bench_run->add_option("scenario", o->bench_run_options.scenario, "Scenario YAML file")->required()->check(CLI::ExistingFile);
  bench_run->add_option("--repeat", o->bench_run_options.repeat, "Number of runs")->check(CLI::Range(1, 1000))->capture_default_str();
  auto* bench_threads_option = bench_run->add_option("--threads", o->bench_threads, "Worker threads (0: all cores)")
                                   ->check(CLI::Range(0, 256));
  bench_run->add_option("--json", o->bench_run_options.json, "Also write the figures as JSON to FILE");
  AddPluginOption(bench_run, o->bench_run_options.plugins);
  bench_run->callback([=, &rc] {
    if (bench_threads_option->count() > 0) o->bench_run_options.threads = o->bench_threads;
    rc = servobench::client::BenchRunCommand(o->bench_run_options);
  });
}

#endif

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"servobench: image-based visual servoing of quadrotors with linear MPC, benchmarked.\n"
               "Implements Roque et al., \"Fast Model Predictive Image-Based Visual Servoing for Quadrotors\".\n"
               "Documentation: docs/cli.md; scenario schema: scenarios/README.md."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "servobench 0.1.0");
  int rc = 0;
  CLI::App* bench = AddBenchMpcCommand(app, rc);
  AddIdentifyCommand(app, rc);
  AddLogCommands(app, rc);
#ifdef SERVOBENCH_HAVE_SERVER
  AddRunCommand(app, rc);
  AddMcCommand(app, rc);
  AddSuiteCommand(app, rc);
  AddServiceCommands(app, rc);
  AddControllersCommand(app, rc);
  AddSchemaCommand(app, rc);
  AddFlyCommand(app, rc);
  AddBenchRunCommand(bench, rc);
#else
  (void)bench;
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help / --version exit 0; every usage error exits 2 (as bad input does).
    return app.exit(e) == 0 ? 0 : 2;
  }
  return rc;
}
