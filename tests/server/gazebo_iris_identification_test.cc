// Issue 16 §3's validation inside servobench: an identification flight of
// the Iris-type asymmetric frame with Gazebo's motor model (thrust through
// rotor speed squared, speed lagging 12.5 ms up and 25 ms down) and
// paper_real's sensor noise, identified from its flight log alone (the mass
// given): inertia, thrust at hover and the two time constants must come out
// of the log, and the identified model must remove the steady-state image
// error a rough thrust belief leaves (the MPC has no integral action) --
// asserted on the noise-free re-flight; with noise see step 3. The second
// test takes the same flight through a synthetic PX4 ULog (the route of a
// real vehicle's log) and must identify the same model.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <span>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "servobench/client/identify_command.h"
#include "servobench/estimation/flight_log.h"
#include "servobench/estimation/identification.h"
#include "servobench/estimation/motor_fit.h"
#include "servobench/estimation/ulog_export.h"
#include "servobench/physics/rotor.h"
#include "servobench/server/scenario/scenario.h"
#include "files.h"
#include "identification_flight.h"
#include "px4_ulog_of_flight.h"
#include "scenario_yaml.h"
#include "test_paths.h"

namespace servobench::server {
namespace {

namespace se = servobench::estimation;
namespace st = servobench::testing;
using servobench::testing::FreshDir;
using servobench::testing::ReadText;

std::filesystem::path Scenarios() { return servobench::testing::SourceDir() / "scenarios"; }

using scenario_testing::LoadFileOk;

// The believed thrust map is linear (mixer.h): the tangent of the fitted
// curve g at the flight's mean command u0, which is where it hovers.
std::string ModelYaml(const se::IdentificationResult& r, const se::MotorFitResult& m, double mass_kg) {
  st::ModelFile f;
  f.description = "identified from identify_gazebo_iris (gazebo_iris_identification_test)";
  f.mass_kg = mass_kg;
  f.inertia_kgm2 = st::IdentifiedInertia(r);
  f.thrust_scale = m.at(se::MotorParameterId::kScale).value;
  f.thrust_offset_n = m.hover_thrust_n - f.thrust_scale * m.command_center;
  return f.Yaml();
}

// Identify() then FitMotor() (speed lag), as `identify --motor-lag speed`.
struct Identified {
  se::IdentificationResult id;
  se::MotorFitResult motor;
};
Identified IdentifyWithMotor(const se::FlightLog& log, const se::IdentificationOptions& options) {
  Identified out;
  out.id = se::Identify(log, options);
  EXPECT_TRUE(out.id.ok()) << out.id.message;
  se::MotorFitOptions motor_options;
  motor_options.lag = se::MotorLag::kSpeed;
  out.motor = se::FitMotor(log, options, out.id, motor_options);
  EXPECT_TRUE(out.motor.ok()) << out.motor.message;
  return out;
}

// The acceptance for this flight: inertia within 5%, thrust at hover
// within 0.5%, the two time constants within 10% of the truth. The fit's
// command times command_to_n is the simulator's rotor command (N).
void ExpectWithinAcceptance(const Identified& r, const physics::VehicleParams& truth, double command_to_n) {
  for (int axis = 0; axis < 3; ++axis) {
    const auto& inertia = r.id.at(static_cast<se::ParameterId>(static_cast<int>(se::ParameterId::kInertiaX) + axis));
    EXPECT_TRUE(inertia.identifiable) << axis << ": " << inertia.note;
    EXPECT_NEAR(inertia.value / truth.body.inertia_kgm2[axis], 1.0, 0.05) << axis;
  }
  const auto& up = r.motor.at(se::MotorParameterId::kTimeConstantUp);
  const auto& down = r.motor.at(se::MotorParameterId::kTimeConstantDown);
  EXPECT_TRUE(up.identifiable) << up.note;
  EXPECT_TRUE(down.identifiable) << down.note;
  EXPECT_NEAR(up.value / truth.rotor.up_time_constant_s(), 1.0, 0.10);
  EXPECT_NEAR(down.value / truth.rotor.down_time_constant_s(), 1.0, 0.10);
  const double hover_true_n = physics::TrueThrustTarget(truth.rotor, r.motor.command_center * command_to_n);
  EXPECT_NEAR(r.motor.hover_thrust_n / hover_true_n, 1.0, 0.005);
}

TEST(GazeboIrisIdentification, IdentifiedFromTheLogAloneAndShrinksSteadyStateTenfold) {
  // 1. The identification flight and its log, as `run --log` writes it.
  const Scenario excitation = LoadFileOk(Scenarios() / "identify_gazebo_iris.yaml");
  const std::filesystem::path dir = FreshDir("gazebo_iris_identification", /*create=*/true);
  const st::LoggedFlight flight = st::FlyAndLog(excitation, dir, "iris.csv");

  // 2. Identification: the mass and the frame's geometry known, nothing else.
  const physics::VehicleParams& truth = excitation.vehicles[0].truth;
  se::IdentificationOptions options;
  options.mass_kg = truth.body.mass_kg;
  options.geometry = truth.rotor_geometry;
  const Identified r = IdentifyWithMotor(flight.log, options);
  ASSERT_TRUE(r.id.ok() && r.motor.ok());
  st::PrintIdentified(r.id);
  st::PrintMotorFit(r.motor);
  ExpectWithinAcceptance(r, truth, 1.0);
  const se::MotorFitResult& motor = r.motor;
  const se::IdentificationResult& id = r.id;

  // 3. iris_gazebo_real flown with the identified model file vs its rough
  // belief: noise-free (the belief's static error alone) and with
  // paper_real's noise. With noise, the command dither the noise causes is
  // rectified by the asymmetric motor (it spins up faster than down, so the
  // mean thrust lies ~1% above the static curve), a steady error no static
  // thrust map can remove: measured 10-20 px with the identified model, and
  // ~1 px when the same vehicle has T_up = T_down (docs/identification.md).
  std::ofstream(dir / "model.yaml") << ModelYaml(id, motor, truth.body.mass_kg);
  const std::string text = ReadText(Scenarios() / "iris_gazebo_real.yaml");
  const std::string identified_text = st::WithModelFile(text, "model.yaml");
  const auto without_noise = [](std::string t) {
    for (const auto& [from, to] :
         {std::pair<std::string, std::string>{"velocity_mps: 0.005, attitude_deg: 0.1, body_rates_dps: 0.2, specific_force_mps2: 0.05",
                                              "velocity_mps: 0, attitude_deg: 0, body_rates_dps: 0, specific_force_mps2: 0"},
          {"pixel_noise_px: 0.3", "pixel_noise_px: 0"},
          {"disparity_noise_px: 0.1", "disparity_noise_px: 0"}}) {
      const std::size_t p = t.find(from);
      EXPECT_NE(p, std::string::npos) << from;
      if (p != std::string::npos) t.replace(p, from.size(), to);
    }
    return t;
  };
  std::ofstream(dir / "nominal_noise_free.yaml") << without_noise(text);
  std::ofstream(dir / "identified_noise_free.yaml") << without_noise(identified_text);
  std::ofstream(dir / "identified.yaml") << identified_text;
  const Scenario nominal = LoadFileOk(Scenarios() / "iris_gazebo_real.yaml");
  const Scenario identified = LoadFileOk(dir / "identified.yaml");
  const Scenario nominal_nf = LoadFileOk(dir / "nominal_noise_free.yaml");
  const Scenario identified_nf = LoadFileOk(dir / "identified_noise_free.yaml");
  std::filesystem::remove_all(dir);
  const std::vector<st::SteadyStatePair> with_noise = st::CompareSteadyState(nominal, identified);
  const std::vector<st::SteadyStatePair> noise_free = st::CompareSteadyState(nominal_nf, identified_nf);
  ASSERT_EQ(with_noise.size(), noise_free.size());
  for (std::size_t i = 0; i < with_noise.size(); ++i) {
    const st::SteadyStatePair& n = with_noise[i];
    const st::SteadyStatePair& c = noise_free[i];
    std::printf("%-12s steady_state_px noise-free: nominal %8.3f identified %8.3f (%.0fx); with noise: nominal %8.3f "
                "identified %8.3f (%.1fx)\n",
                n.segment.c_str(), c.nominal_px, c.identified_px, c.nominal_px / c.identified_px, n.nominal_px,
                n.identified_px, n.nominal_px / n.identified_px);
    EXPECT_GE(c.nominal_px, 10.0 * c.identified_px) << c.segment;
    EXPECT_EQ(n.identified_features_lost_steps, 0) << n.segment;
    EXPECT_EQ(c.identified_features_lost_steps, 0) << c.segment;
  }
}

// The same flight through the ULog route: written as the PX4 log a real
// vehicle would have logged (tests/support/px4_ulog_of_flight.h: PX4's
// topics and frames, float32 fields, the geometry as CA_ROTOR* parameters,
// normalised actuator_motors), converted by the exporter and identified with
// the geometry the log carries, as `servobench identify FILE.ulg` does.
// Compared with the CSV route on the same actuator signal (the CSV's rotor
// commands normalised the same way, in double): the ULog stores float32, a
// relative rounding of <= 2^-24 (6e-8) per value, so the exported log agrees
// with the CSV to that, and the identified parameters, a least-squares fit
// over ~6000 rows of such values, to far below their own standard
// deviations (>= 2e-4 relative here): asserted to 1e-5 relative, measured
// <= 3e-7 (docs/identification.md).
TEST(GazeboIrisIdentification, ThroughASyntheticPx4UlogGivesTheCsvResult) {
  const Scenario excitation = LoadFileOk(Scenarios() / "identify_gazebo_iris.yaml");
  const physics::VehicleParams& truth = excitation.vehicles[0].truth;
  const std::filesystem::path dir = FreshDir("gazebo_iris_ulog", /*create=*/true);
  const st::LoggedFlight flight = st::FlyAndLog(excitation, dir, "iris.csv");
  std::filesystem::remove_all(dir);
  const double full_scale_n = truth.rotor.max_thrust_n;
  const std::string ulog = st::Px4UlogOfFlight(flight.log, truth.rotor_geometry, full_scale_n);

  se::UlogExportReport report;
  const auto exported = se::ExportUlog(
      std::span(reinterpret_cast<const std::uint8_t*>(ulog.data()), ulog.size()), se::UlogExportMapping{}, &report);
  ASSERT_TRUE(exported) << exported.error().message;
  ASSERT_TRUE(report.geometry) << report.geometry_note;
  for (int i = 0; i < kRotorCount; ++i) {
    const auto k = static_cast<std::size_t>(i);
    EXPECT_LT((report.geometry->positions_m[k] - truth.rotor_geometry.positions_m[k]).norm(), 1e-7) << i;
    EXPECT_EQ(report.geometry->spin[k], truth.rotor_geometry.spin[k]) << i;
  }
  EXPECT_NEAR(report.geometry->yaw_moment_per_thrust_m / truth.rotor_geometry.yaw_moment_per_thrust_m, 1.0, 1e-7);

  // The CSV with its rotor commands as the normalised throttle PX4 logs.
  se::FlightLog csv = flight.log;
  csv.columns.rotor_cmd = false;
  csv.columns.motor_u = true;
  for (se::FlightLogSample& s : csv.samples) {
    s.motor_u = s.rotor_cmd_n / full_scale_n;
    s.rotor_cmd_n.setConstant(se::kNaN);
  }
  ASSERT_EQ(exported->samples.size(), csv.samples.size());
  const double f32 = 1.2e-7;  // 2^-23: a float's rounding and the export's arithmetic on it
  for (std::size_t k = 0; k < csv.samples.size(); ++k) {
    const se::FlightLogSample& a = csv.samples[k];
    const se::FlightLogSample& b = exported->samples[k];
    ASSERT_NEAR(b.t_s, a.t_s, 1e-9) << k;
    ASSERT_LT((b.omega_B_radps - a.omega_B_radps).norm(), f32 * (1 + a.omega_B_radps.norm())) << k;
    ASSERT_LT((b.specific_force_B_mps2 - a.specific_force_B_mps2).norm(), f32 * (1 + a.specific_force_B_mps2.norm()))
        << k;
    ASSERT_LT(b.q_WB.angularDistance(a.q_WB), 4 * f32) << k;
    ASSERT_LT((b.v_W_mps - a.v_W_mps).norm(), f32 * (1 + a.v_W_mps.norm())) << k;
    ASSERT_LT((b.p_W_m - a.p_W_m).norm(), f32 * (1 + a.p_W_m.norm())) << k;
    ASSERT_LT((b.motor_u - a.motor_u).cwiseAbs().maxCoeff(), f32) << k;
  }

  se::IdentificationOptions csv_options;
  csv_options.mass_kg = truth.body.mass_kg;
  csv_options.geometry = truth.rotor_geometry;
  se::IdentificationOptions ulog_options = csv_options;
  ulog_options.geometry = *report.geometry;
  const Identified from_csv = IdentifyWithMotor(csv, csv_options);
  const Identified from_ulog = IdentifyWithMotor(*exported, ulog_options);
  ASSERT_TRUE(from_ulog.id.ok() && from_ulog.motor.ok() && from_csv.id.ok() && from_csv.motor.ok());
  st::PrintIdentified(from_ulog.id);
  st::PrintMotorFit(from_ulog.motor);
  auto same = [](const se::IdentifiedParameter& a, const se::IdentifiedParameter& b, const std::string& what) {
    EXPECT_EQ(a.identifiable, b.identifiable) << what;
    const double d = std::abs(b.value - a.value) / std::max(std::abs(a.value), 1e-12);
    std::printf("%-28s csv %14.8g ulog %14.8g  relative difference %.2g (std / value %.2g)\n", what.c_str(), a.value,
                b.value, d, a.std / std::max(std::abs(a.value), 1e-12));
    EXPECT_LE(d, 1e-5) << what << ": csv " << a.value << ", ulog " << b.value;
  };
  for (std::size_t j = 0; j < from_csv.id.parameters.size(); ++j)
    same(from_csv.id.parameters[j], from_ulog.id.parameters[j], std::string(se::ToString(from_csv.id.parameters[j].id)));
  for (int j = 0; j < se::kNumMotorParameters; ++j)
    same(from_csv.motor.parameters[static_cast<std::size_t>(j)], from_ulog.motor.parameters[static_cast<std::size_t>(j)],
         "motor " + std::string(se::ToString(static_cast<se::MotorParameterId>(j))));
  EXPECT_NEAR(from_ulog.motor.hover_thrust_n / from_csv.motor.hover_thrust_n, 1.0, 1e-5);
  // And the truth, as the CSV route is held to.
  ExpectWithinAcceptance(from_ulog, truth, full_scale_n);
}

// Issue 16's open item on the noisy re-flight (docs/identification.md): with
// paper_real's noise the controller's rotor commands dither, and the
// identified asymmetric motor (faster up than down) turns that dither into a
// mean thrust above the static curve, which the belief's static tangent map
// misses. Tried here: predict that bias from the identified motor model
// alone, run over the rotor commands of a flight of the same mission with
// the rough belief (a flight the user has anyway), and add it to the
// believed thrust offset ("the effective static map at the dither level").
// That leaves a per-segment error (the dither level, hence the bias, differs
// by segment: PrintWindows). Then the fix: the identified lag as the
// believed model's lag_compensation, so the command tracker predicts each
// rotor's bias from its own recent commands while flying and corrects the
// wrench for it (controllers/rotor_lag_compensation.h).
// Nothing here uses the truth except to report how good the prediction is.
// Step 1 re-identifies as the first test does.
//
// MeanLagBias: the identified speed lag run at the physics' 1 kHz over each
// rotor's logged commands (held over each 10 ms tick), minus the belief's
// tangent map, averaged over the rotors and the ticks from t_from_s on
// (after the take-off transient). MeanTrueBias: the same from the log's true
// rotor thrusts (simulated logs only), to check the prediction.
double MeanLagBias(const se::FlightLog& log, const se::MotorFitResult& m, double t_from_s) {
  const double T_up = m.at(se::MotorParameterId::kTimeConstantUp).value;
  const double T_down = m.at(se::MotorParameterId::kTimeConstantDown).value;
  const double scale = m.at(se::MotorParameterId::kScale).value;
  const double quad = m.at(se::MotorParameterId::kQuad).value;
  const double u0 = m.command_center, g0 = m.at(se::MotorParameterId::kOffset).value;
  double sum = 0.0;
  long count = 0;
  constexpr int kSub = 10;  // the physics' 1 kHz inside each 100 Hz command interval
  for (int i = 0; i < 4; ++i) {
    double w = -1.0;
    for (std::size_t k = 0; k + 1 < log.samples.size(); ++k) {
      const double x = log.samples[k].rotor_cmd_n[i] - u0;
      const double target = std::max(g0 + scale * x + quad * x * x, 0.0);
      const double tangent = g0 + scale * x;  // what the belief's linear map says
      const double w_target = std::sqrt(target);
      if (w < 0) w = w_target;
      const double h = (log.samples[k + 1].t_s - log.samples[k].t_s) / kSub;
      for (int s = 0; s < kSub; ++s) {
        w = w_target + (w - w_target) * std::exp(-h / (w_target > w ? T_up : T_down));
        if (log.samples[k].t_s >= t_from_s) {
          sum += w * w - tangent;
          ++count;
        }
      }
    }
  }
  return count > 0 ? sum / static_cast<double>(count) : 0.0;
}

double MeanTrueBias(const se::FlightLog& log, const se::MotorFitResult& m, double t_from_s) {
  const double scale = m.at(se::MotorParameterId::kScale).value;
  const double u0 = m.command_center, g0 = m.at(se::MotorParameterId::kOffset).value;
  double sum = 0.0;
  long count = 0;
  for (const auto& s : log.samples) {
    if (s.t_s < t_from_s) continue;
    for (int i = 0; i < 4; ++i) {
      sum += s.rotor_thrust_n[i] - (g0 + scale * (s.rotor_cmd_n[i] - u0));
      ++count;
    }
  }
  return sum / static_cast<double>(count);
}

// Where the rest of the error was (docs/identification.md): per rotor and
// per window (each segment, and its last second, where the steady state is
// measured), the true rectified bias (the log's rotor thrusts minus the
// tangent map), the identified lag's prediction, the roll/pitch torque of the
// true bias, the rotor commands' standard deviation (the dither) and the mean
// position. The bias follows the dither, which differs by segment (0.03 N
// per rotor at hold, 0.06 N 0.5 m away), so one flight-mean offset
// over-corrects some segments and under-corrects others; the torque part is
// small (< 0.007 N m).
void PrintWindows(const char* tag, const se::FlightLog& log, const se::MotorFitResult& m,
                  const RotorGeometry& g) {
  const double scale = m.at(se::MotorParameterId::kScale).value;
  const double u0 = m.command_center, g0 = m.at(se::MotorParameterId::kOffset).value;
  const double T_up = m.at(se::MotorParameterId::kTimeConstantUp).value;
  const double T_down = m.at(se::MotorParameterId::kTimeConstantDown).value;
  const double quad = m.at(se::MotorParameterId::kQuad).value;
  // predicted per sample per rotor
  std::vector<Eigen::Vector4d> pred(log.samples.size(), Eigen::Vector4d::Zero());
  for (int i = 0; i < 4; ++i) {
    double w = -1.0;
    for (std::size_t k = 0; k + 1 < log.samples.size(); ++k) {
      const double x = log.samples[k].rotor_cmd_n[i] - u0;
      const double target = std::max(g0 + scale * x + quad * x * x, 0.0);
      const double tangent = g0 + scale * x;
      const double wt = std::sqrt(target);
      if (w < 0) w = wt;
      const double h = (log.samples[k + 1].t_s - log.samples[k].t_s) / 10;
      double acc = 0;
      for (int s = 0; s < 10; ++s) { w = wt + (w - wt) * std::exp(-h / (wt > w ? T_up : T_down)); acc += w * w - tangent; }
      pred[k][i] = acc / 10;
    }
  }
  const double win[][2] = {{2, 10}, {9, 10}, {30, 35}, {34, 35}, {55, 60}, {59, 60}, {80, 85}, {84, 85}};
  for (const auto& wnd : win) {
    Eigen::Vector4d tb = Eigen::Vector4d::Zero(), pb = Eigen::Vector4d::Zero(), cs = Eigen::Vector4d::Zero(), cs2 = cs;
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    int n = 0;
    for (std::size_t k = 0; k + 1 < log.samples.size(); ++k) {
      const auto& s = log.samples[k];
      if (s.t_s < wnd[0] || s.t_s >= wnd[1]) continue;
      for (int i = 0; i < 4; ++i) tb[i] += s.rotor_thrust_n[i] - (g0 + scale * (s.rotor_cmd_n[i] - u0));
      pb += pred[k]; cs += s.rotor_cmd_n; cs2 += s.rotor_cmd_n.cwiseProduct(s.rotor_cmd_n); p += s.p_W_m; ++n;
    }
    tb /= n; pb /= n; cs /= n; cs2 /= n; p /= n;
    Eigen::Vector3d tau = Eigen::Vector3d::Zero();
    for (int i = 0; i < 4; ++i) {
      const auto k = static_cast<std::size_t>(i);
      tau.x() += g.positions_m[k].y() * tb[i]; tau.y() -= g.positions_m[k].x() * tb[i];
    }
    const Eigen::Vector4d sd = (cs2 - cs.cwiseProduct(cs)).cwiseSqrt();
    std::printf("%s [%g,%g] true %.4f %.4f %.4f %.4f sum %.4f | pred %.4f %.4f %.4f %.4f sum %.4f | tau_rp %.5f %.5f | cmd sd %.3f %.3f %.3f %.3f | p %.4f %.4f %.4f\n",
                tag, wnd[0], wnd[1], tb[0], tb[1], tb[2], tb[3], tb.sum(), pb[0], pb[1], pb[2], pb[3], pb.sum(), tau.x(), tau.y(),
                sd[0], sd[1], sd[2], sd[3], p.x(), p.y(), p.z());
  }
}

// The lag compensation the scenario's model file gave the controller is the
// fit's, exactly (the model file has shortest round-trip numbers).
void ExpectLagCompensationOf(const se::MotorFitResult& m, const Scenario& s) {
  const auto& c = s.vehicles[0].controller.model.lag_compensation;
  ASSERT_TRUE(c.has_value()) << "no rotors.lag_compensation in the model file";
  EXPECT_EQ(c->time_constant_up_s, m.at(se::MotorParameterId::kTimeConstantUp).value);
  EXPECT_EQ(c->time_constant_down_s, m.at(se::MotorParameterId::kTimeConstantDown).value);
  EXPECT_EQ(c->thrust_quad_n_per_n2, m.at(se::MotorParameterId::kQuad).value);
  EXPECT_EQ(c->command_center_n, m.command_center);
  EXPECT_EQ(c->averaging_time_s, controllers::RotorLagCompensation{}.averaging_time_s);
}

TEST(GazeboIrisIdentification, NoisyReflightWithTheDitherBiasInTheBelief) {
  const Scenario excitation = LoadFileOk(Scenarios() / "identify_gazebo_iris.yaml");
  const physics::VehicleParams& truth = excitation.vehicles[0].truth;
  const std::filesystem::path dir = FreshDir("gazebo_iris_noisy", /*create=*/true);
  const st::LoggedFlight flight = st::FlyAndLog(excitation, dir, "iris.csv");
  se::IdentificationOptions options;
  options.mass_kg = truth.body.mass_kg;
  options.geometry = truth.rotor_geometry;
  const Identified r = IdentifyWithMotor(flight.log, options);
  ASSERT_TRUE(r.id.ok() && r.motor.ok());

  const Scenario nominal = LoadFileOk(Scenarios() / "iris_gazebo_real.yaml");
  const st::LoggedFlight rough = st::FlyAndLog(nominal, dir, "rough.csv");
  const double predicted = MeanLagBias(rough.log, r.motor, 2.0);
  const double actual = MeanTrueBias(rough.log, r.motor, 2.0);
  std::printf("dither bias over the rough-belief flight: predicted %.4f N per rotor, true %.4f N (hover %.3f N)\n",
              predicted, actual, r.motor.hover_thrust_n);
  // The explanation of docs/identification.md: the bias is what the
  // identified lag predicts (measured 0.0396 against 0.0391 N, ~1.1% of hover).
  EXPECT_NEAR(predicted / actual, 1.0, 0.05);
  EXPECT_GT(actual, 0.005 * r.motor.hover_thrust_n);

  const std::string text = ReadText(Scenarios() / "iris_gazebo_real.yaml");
  const std::string plain = ModelYaml(r.id, r.motor, truth.body.mass_kg);
  st::ModelFile f;
  f.description = "identified, with the predicted dither bias";
  f.mass_kg = truth.body.mass_kg;
  f.inertia_kgm2 = st::IdentifiedInertia(r.id);
  f.thrust_scale = r.motor.at(se::MotorParameterId::kScale).value;
  f.thrust_offset_n = r.motor.hover_thrust_n - f.thrust_scale * r.motor.command_center + predicted;
  std::ofstream(dir / "plain.yaml") << plain;
  std::ofstream(dir / "dither.yaml") << f.Yaml();
  std::ofstream(dir / "s_plain.yaml") << st::WithModelFile(text, "plain.yaml");
  std::ofstream(dir / "s_dither.yaml") << st::WithModelFile(text, "dither.yaml");
  const Scenario s_plain = LoadFileOk(dir / "s_plain.yaml");
  const Scenario s_dither = LoadFileOk(dir / "s_dither.yaml");
  const st::LoggedFlight with_dither = st::FlyAndLog(s_dither, dir, "dither.csv");
  std::printf("dither bias over the re-flight with it: predicted %.4f N, true %.4f N\n",
              MeanLagBias(with_dither.log, r.motor, 2.0), MeanTrueBias(with_dither.log, r.motor, 2.0));
  // The lag compensation (controller.model.rotors.lag_compensation): the
  // model file as a user gets it, `servobench identify iris.csv --mass-kg
  // 1.5 --geometry iris_geometry.yaml --motor-lag speed -o lag.yaml` (the
  // same fit as IdentifyWithMotor's), which writes the identified lag and
  // curvature because the log identifies both time constants.
  std::ofstream(dir / "iris_geometry.yaml") << client::GeometryYaml(truth.rotor_geometry);
  client::IdentifyCommandOptions identify;
  identify.log = dir / "iris.csv";
  identify.mass_kg = truth.body.mass_kg;
  identify.geometry = dir / "iris_geometry.yaml";
  identify.motor_lag = "speed";
  identify.model = dir / "lag.yaml";
  identify.quiet = true;
  ASSERT_EQ(client::IdentifyCommand(identify), 0);
  std::ofstream(dir / "s_lag.yaml") << st::WithModelFile(text, "lag.yaml");
  const Scenario s_lag = LoadFileOk(dir / "s_lag.yaml");
  ExpectLagCompensationOf(r.motor, s_lag);
  // The noise floor: the same vehicle with T_down = T_up (no rectified
  // bias for a model to miss), same noise, flown with the plain identified
  // model.
  {
    std::string no_lag = st::WithModelFile(text, "plain.yaml");
    const std::string from = "time_constant_down_s: 0.025";
    ASSERT_NE(no_lag.find(from), std::string::npos);
    no_lag.replace(no_lag.find(from), from.size(), "time_constant_down_s: 0.0125");
    std::ofstream(dir / "s_floor.yaml") << no_lag;
  }
  const Scenario s_floor = LoadFileOk(dir / "s_floor.yaml");
  const st::LoggedFlight with_lag = st::FlyAndLog(s_lag, dir, "lag.csv");
  PrintWindows("lagcomp", with_lag.log, r.motor, truth.rotor_geometry);
  PrintWindows("rough", rough.log, r.motor, truth.rotor_geometry);
  PrintWindows("offset", with_dither.log, r.motor, truth.rotor_geometry);
  std::filesystem::remove_all(dir);
  const auto a = st::CompareSteadyState(nominal, s_plain);
  const auto c = st::CompareSteadyState(nominal, s_lag);
  for (std::size_t i = 0; i < c.size(); ++i)
    std::printf("%-12s lag compensation %8.3f (%.1fx)\n", c[i].segment.c_str(), c[i].identified_px, c[i].nominal_px / c[i].identified_px);
  const auto b = st::CompareSteadyState(nominal, s_dither);
  const auto floor = st::CompareSteadyState(nominal, s_floor);
  for (std::size_t i = 0; i < floor.size(); ++i)
    std::printf("%-12s floor (T_down = T_up, plain identified) %8.3f; lag compensation / floor %.2f\n",
                floor[i].segment.c_str(), floor[i].identified_px, c[i].identified_px / floor[i].identified_px);
  for (std::size_t i = 0; i < a.size(); ++i)
    std::printf("%-12s with noise: rough %8.3f identified %8.3f (%.1fx) identified + dither bias %8.3f (%.1fx)\n",
                a[i].segment.c_str(), a[i].nominal_px, a[i].identified_px, a[i].nominal_px / a[i].identified_px,
                b[i].identified_px, b[i].nominal_px / b[i].identified_px);
  // The flight-mean offset: measured 2.2-10.2x against the rough belief,
  // better than the plain identified model in every segment. The lag
  // compensation (the tracker predicting each rotor's bias from its own
  // commands, so per segment and per rotor): measured 29.3 / 9.0 / 26.6 /
  // 22.8x; asserted >= 10x where measured so, and better than the offset
  // everywhere. 0.5 m away it is at the noise floor: 1.84 px with the lag
  // compensation against 2.29 px for the vehicle without the asymmetric lag
  // (the floor flight), while 10x would need 1.65 px; what is left there is
  // a lateral image wander the noise drives (the same in every belief,
  // docs/identification.md). So there: >= 8x, and within 1.3x of the floor
  // in every segment (measured 1.19 / 0.80 / 0.99 / 1.16).
  ASSERT_EQ(c.size(), a.size());
  ASSERT_EQ(floor.size(), a.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_LT(b[i].identified_px, a[i].identified_px) << a[i].segment;
    EXPECT_EQ(b[i].identified_features_lost_steps, 0) << b[i].segment;
    EXPECT_LT(c[i].identified_px, b[i].identified_px) << c[i].segment;
    EXPECT_EQ(c[i].identified_features_lost_steps, 0) << c[i].segment;
    const double required = c[i].segment == "x_away_0.5m" ? 8.0 : 10.0;
    EXPECT_GE(c[i].nominal_px, required * c[i].identified_px) << c[i].segment;
    EXPECT_LE(c[i].identified_px, 1.3 * floor[i].identified_px) << c[i].segment;
    EXPECT_EQ(floor[i].identified_features_lost_steps, 0) << floor[i].segment;
  }
}

}  // namespace
}  // namespace servobench::server
