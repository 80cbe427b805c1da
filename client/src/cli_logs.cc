// `identify` and `log ...` (cli_commands.h).
#include "cli_commands.h"

#include <memory>
#include <vector>

#include "servobench/client/identify_command.h"
#include "servobench/client/log_command.h"

namespace servobench::cli {
namespace {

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

}  // namespace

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
                       "list: [{position_m: [x, y, z], spin: cw|ccw[, yaw_moment_per_thrust_m: c_i]} x 4] (body FLU, m);\n"
                       "yaw_moment_per_thrust_m (common; default the rotors' mean; the fit scales it, keeping c_i / c).\n"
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
                       "and the thrust curve, with the lag on thrust or rotor speed (Gazebo: speed); none: skip.\n"
                       "speed: the model also gets rotors.lag_compensation (the controller corrects the mean thrust\n"
                       "a dithering command gains through the lag) when the log identifies both time constants\n"
                       "(rotor-command and wrench logs; the report says why when it is left out)")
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

}  // namespace servobench::cli
