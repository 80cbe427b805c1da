// Issue 16 §3's validation inside servobench: an identification flight of
// the Iris-type asymmetric frame with Gazebo's motor model (thrust through
// rotor speed squared, speed lagging 12.5 ms up and 25 ms down) and
// paper_real's sensor noise, identified from its flight log alone (the mass
// given): inertia, thrust at hover and the two time constants must come out
// of the log, and the identified model must remove the steady-state image
// error a rough thrust belief leaves (the MPC has no integral action) --
// asserted on the noise-free re-flight; with noise see step 3.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "servobench/estimation/flight_log.h"
#include "servobench/estimation/identification.h"
#include "servobench/estimation/motor_fit.h"
#include "servobench/physics/rotor.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/report/outputs.h"
#include "servobench/server/scenario/scenario.h"
#include "files.h"
#include "scenario_yaml.h"
#include "test_paths.h"

namespace servobench::server {
namespace {

namespace se = servobench::estimation;
using servobench::testing::FreshDir;
using servobench::testing::ReadText;

std::filesystem::path Scenarios() { return servobench::testing::SourceDir() / "scenarios"; }

using scenario_testing::LoadFileOk;

// The believed thrust map is linear (mixer.h): the tangent of the fitted
// curve g at the flight's mean command u0, which is where it hovers.
std::string ModelYaml(const se::IdentificationResult& r, const se::MotorFitResult& m, double mass_kg) {
  using se::MotorParameterId;
  using se::ParameterId;
  const double slope = m.at(MotorParameterId::kScale).value;
  const double offset = m.hover_thrust_n - slope * m.command_center;
  std::ostringstream y;
  y.precision(10);
  y << "description: identified from identify_gazebo_iris (gazebo_iris_identification_test)\n"
    << "mass_kg: " << mass_kg << "\n"
    << "inertia_kgm2: [" << r.at(ParameterId::kInertiaX).value << ", " << r.at(ParameterId::kInertiaY).value << ", "
    << r.at(ParameterId::kInertiaZ).value << "]\n"
    << "rotors:\n"
    << "  thrust_scale: " << slope << "\n"
    << "  thrust_offset_n: " << offset << "\n";
  return y.str();
}

TEST(GazeboIrisIdentification, IdentifiedFromTheLogAloneAndShrinksSteadyStateTenfold) {
  // 1. The identification flight and its log, as `run --log` writes it.
  const Scenario excitation = LoadFileOk(Scenarios() / "identify_gazebo_iris.yaml");
  const EpisodeRecording flight = RunEpisode(excitation);
  ASSERT_EQ(flight.vehicles.size(), 1u);
  ASSERT_FALSE(flight.vehicles[0].crashed);
  const std::filesystem::path dir = FreshDir("gazebo_iris_identification", /*create=*/true);
  ASSERT_EQ(WriteFlightLogCsv(flight.vehicles[0], dir / "iris.csv"), std::nullopt);
  const se::FlightLogRead read = se::ReadFlightLogCsv(dir / "iris.csv");
  ASSERT_TRUE(read.log.has_value()) << read.error;

  // 2. Identification: the mass and the frame's geometry known, nothing else.
  const physics::VehicleParams& truth = excitation.vehicles[0].truth;
  se::IdentificationOptions options;
  options.mass_kg = truth.body.mass_kg;
  options.geometry = truth.rotor_geometry;
  const se::IdentificationResult id = se::Identify(*read.log, options);
  ASSERT_TRUE(id.ok()) << id.message;
  se::MotorFitOptions motor_options;
  motor_options.lag = se::MotorLag::kSpeed;
  const se::MotorFitResult motor = se::FitMotor(*read.log, options, id, motor_options);
  ASSERT_TRUE(motor.ok()) << motor.message;
  for (const auto& p : id.parameters)
    std::printf("%-28s %12.6g  std %10.3g  %s %s\n", std::string(se::ToString(p.id)).c_str(), p.value, p.std,
                p.identifiable ? "identifiable" : "not identifiable", p.note.c_str());
  for (int j = 0; j < se::kNumMotorParameters; ++j) {
    const auto& p = motor.parameters[static_cast<std::size_t>(j)];
    std::printf("motor %-22s %12.6g  std %10.3g  %s %s\n",
                std::string(se::ToString(static_cast<se::MotorParameterId>(j))).c_str(), p.value, p.std,
                p.identifiable ? "identifiable" : "not identifiable", p.note.c_str());
  }
  std::printf("%s; u0 = %.4f N\n", motor.message.c_str(), motor.command_center);

  for (int axis = 0; axis < 3; ++axis) {
    const auto& inertia = id.at(static_cast<se::ParameterId>(static_cast<int>(se::ParameterId::kInertiaX) + axis));
    EXPECT_TRUE(inertia.identifiable) << axis << ": " << inertia.note;
    EXPECT_NEAR(inertia.value / truth.body.inertia_kgm2[axis], 1.0, 0.05) << axis;
  }
  const double hover_true_n = physics::TrueThrustTarget(truth.rotor, motor.command_center);
  EXPECT_NEAR(motor.hover_thrust_n / hover_true_n, 1.0, 0.005);
  const auto& up = motor.at(se::MotorParameterId::kTimeConstantUp);
  const auto& down = motor.at(se::MotorParameterId::kTimeConstantDown);
  EXPECT_TRUE(up.identifiable) << up.note;
  EXPECT_TRUE(down.identifiable) << down.note;
  EXPECT_NEAR(up.value / truth.rotor.up_time_constant_s(), 1.0, 0.10);
  EXPECT_NEAR(down.value / truth.rotor.down_time_constant_s(), 1.0, 0.10);

  // 3. iris_gazebo_real flown with the identified model file vs its rough
  // belief: noise-free (the belief's static error alone) and with
  // paper_real's noise. With noise, the command dither the noise causes is
  // rectified by the asymmetric motor (it spins up faster than down, so the
  // mean thrust lies ~1% above the static curve), a steady error no static
  // thrust map can remove: measured 10-20 px with the identified model, and
  // ~1 px when the same vehicle has T_up = T_down (docs/identification.md).
  std::ofstream(dir / "model.yaml") << ModelYaml(id, motor, truth.body.mass_kg);
  const std::string text = ReadText(Scenarios() / "iris_gazebo_real.yaml");
  const std::size_t at = text.rfind("      model:\n");
  ASSERT_NE(at, std::string::npos);
  const std::string identified_text = text.substr(0, at) + "      model: model.yaml\n";  // the model block ends the file
  const auto noise_free = [](std::string t) {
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
  std::ofstream(dir / "nominal_noise_free.yaml") << noise_free(text);
  std::ofstream(dir / "identified_noise_free.yaml") << noise_free(identified_text);
  std::ofstream(dir / "identified.yaml") << identified_text;
  const Scenario nominal = LoadFileOk(Scenarios() / "iris_gazebo_real.yaml");
  const Scenario identified = LoadFileOk(dir / "identified.yaml");
  const Scenario nominal_nf = LoadFileOk(dir / "nominal_noise_free.yaml");
  const Scenario identified_nf = LoadFileOk(dir / "identified_noise_free.yaml");
  std::filesystem::remove_all(dir);
  const RunMetrics a = ComputeMetrics(RunEpisode(nominal), nominal.metrics);
  const RunMetrics b = ComputeMetrics(RunEpisode(identified), identified.metrics);
  const RunMetrics a_nf = ComputeMetrics(RunEpisode(nominal_nf), nominal_nf.metrics);
  const RunMetrics b_nf = ComputeMetrics(RunEpisode(identified_nf), identified_nf.metrics);
  ASSERT_EQ(a.vehicles[0].segments.size(), b.vehicles[0].segments.size());
  for (std::size_t i = 0; i < a.vehicles[0].segments.size(); ++i) {
    const auto& sa = a.vehicles[0].segments[i];
    const auto& sb = b.vehicles[0].segments[i];
    const auto& sa_nf = a_nf.vehicles[0].segments[i];
    const auto& sb_nf = b_nf.vehicles[0].segments[i];
    std::printf("%-12s steady_state_px noise-free: nominal %8.3f identified %8.3f (%.0fx); with noise: nominal %8.3f "
                "identified %8.3f (%.1fx)\n",
                sa.name.c_str(), sa_nf.steady_state_px, sb_nf.steady_state_px,
                sa_nf.steady_state_px / sb_nf.steady_state_px, sa.steady_state_px, sb.steady_state_px,
                sa.steady_state_px / sb.steady_state_px);
    EXPECT_GE(sa_nf.steady_state_px, 10.0 * sb_nf.steady_state_px) << sa.name;
    EXPECT_EQ(sb.features_lost_steps, 0) << sb.name;
    EXPECT_EQ(sb_nf.features_lost_steps, 0) << sb.name;
  }
}

}  // namespace
}  // namespace servobench::server
