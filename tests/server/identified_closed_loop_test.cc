// Issue 7's headline, end to end: fly scenarios/identify_excitation.yaml,
// identify the thrust mapping and inertia from its flight log (Ceres,
// estimation/identification.h) with the true mass, write the identified
// model in the contract's file format, fly scenarios/paper_real.yaml with
// that file as controller.model, and compare the steady-state image error
// with the nominal belief: the identified model must shrink it >= 10x in
// every segment (each 1% of thrust error is worth ~20 px, docs/architecture.md, "No integral action").
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "servobench/estimation/flight_log.h"
#include "servobench/estimation/identification.h"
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

// The contract's model file (what `servobench identify -o` writes).
std::string ModelYaml(const se::IdentificationResult& r, double mass_kg) {
  using se::ParameterId;
  std::ostringstream y;
  y.precision(10);
  y << "description: identified from identify_excitation (identified_closed_loop_test)\n"
    << "mass_kg: " << mass_kg << "\n"
    << "inertia_kgm2: [" << r.at(ParameterId::kInertiaX).value << ", " << r.at(ParameterId::kInertiaY).value << ", "
    << r.at(ParameterId::kInertiaZ).value << "]\n"
    << "rotors:\n"
    << "  thrust_scale: " << r.at(ParameterId::kThrustScale).value << "\n"
    << "  thrust_offset_n: " << r.at(ParameterId::kThrustOffset).value << "\n";
  if (r.at(ParameterId::kTimeConstant).identifiable)
    y << "  time_constant_s: " << r.at(ParameterId::kTimeConstant).value << "\n";
  if (r.at(ParameterId::kYawMomentPerThrust).identifiable)
    y << "  yaw_moment_per_thrust_m: " << r.at(ParameterId::kYawMomentPerThrust).value << "\n";
  y << "identification:\n  log: excitation.csv\n";
  return y.str();
}

TEST(IdentifiedClosedLoopTest, IdentifiedModelShrinksPaperRealSteadyStateTenfold) {
  // 1. The identification flight.
  const Scenario excitation = LoadFileOk(Scenarios() / "identify_excitation.yaml");
  const EpisodeRecording flight = RunEpisode(excitation);
  ASSERT_EQ(flight.vehicles.size(), 1u);
  ASSERT_FALSE(flight.vehicles[0].crashed);
  const RunMetrics flown = ComputeMetrics(flight, excitation.metrics);
  for (const auto& seg : flown.vehicles[0].segments) EXPECT_EQ(seg.features_lost_steps, 0) << seg.name;

  // 2. Its flight log, written and read back as `servobench run --log` and
  // `servobench identify` do (the estimator's noisy signals, not the truth),
  // identified with the true mass and the known geometry.
  const std::filesystem::path dir = FreshDir("identified_closed_loop", /*create=*/true);
  ASSERT_EQ(WriteFlightLogCsv(flight.vehicles[0], dir / "excitation.csv"), std::nullopt);
  const se::FlightLogRead read = se::ReadFlightLogCsv(dir / "excitation.csv");
  ASSERT_TRUE(read.log.has_value()) << read.error;
  se::IdentificationOptions options;
  options.mass_kg = 1.73;
  options.geometry.layout = se::RotorLayout::kX;
  options.geometry.arm_length_m = 0.25;
  options.geometry.yaw_moment_per_thrust_m = 0.016;
  const se::IdentificationResult id = se::Identify(*read.log, options);
  ASSERT_TRUE(id.ok()) << id.message;
  for (const auto& p : id.parameters) {
    std::printf("%-28s %12.6g  std %10.3g  %s %s\n", std::string(se::ToString(p.id)).c_str(), p.value, p.std,
                p.identifiable ? "identifiable" : "not identifiable", p.note.c_str());
  }
  std::printf("validation: rms f %.4g m/s^2, R^2 %.4f; rms w_dot %.4g rad/s^2, R^2 %.4f\n",
              id.validation.rms_specific_force_mps2, id.validation.r2_specific_force,
              id.validation.rms_angular_accel_radps2, id.validation.r2_angular_accel);
  const physics::VehicleParams& truth = excitation.vehicles[0].truth;
  const auto& scale = id.at(se::ParameterId::kThrustScale);
  ASSERT_TRUE(scale.identifiable) << scale.note;
  // What the steady state depends on is the thrust the rotors give at the
  // hover command, so that is where the mapping must be within the issue's
  // 0.3%. Scale and offset separately are strongly correlated here and
  // carry the bias of what the fit cannot see (the truth's drag is not
  // identifiable from this log; measured: each ~2.8 sigma off, in opposite
  // directions); their statistics are estimation's tests' business
  // (tests/estimation), so only a coarse bound is checked here.
  const auto& offset = id.at(se::ParameterId::kThrustOffset);
  const double hover_cmd_n = 1.73 * 9.81 / 4 / truth.rotor.thrust_scale;
  const double hover_true_n = truth.rotor.thrust_scale * hover_cmd_n + truth.rotor.thrust_offset_n;
  EXPECT_NEAR((scale.value * hover_cmd_n + offset.value) / hover_true_n, 1.0, 0.003);
  EXPECT_NEAR(scale.value, truth.rotor.thrust_scale, 0.01);
  EXPECT_NEAR(offset.value, truth.rotor.thrust_offset_n, 0.1);
  for (int axis = 0; axis < 3; ++axis) {
    const auto& inertia = id.at(static_cast<se::ParameterId>(static_cast<int>(se::ParameterId::kInertiaX) + axis));
    EXPECT_TRUE(inertia.identifiable) << axis << ": " << inertia.note;
    EXPECT_NEAR(inertia.value / truth.body.inertia_kgm2[axis], 1.0, 0.05) << axis;
  }

  // 3. paper_real flown with the identified model file vs the nominal belief.
  std::ofstream(dir / "model.yaml") << ModelYaml(id, 1.73);
  std::string text = ReadText(Scenarios() / "paper_real.yaml");
  const std::string inline_model = "      model:\n";
  const std::size_t at = text.rfind(inline_model);
  ASSERT_NE(at, std::string::npos);
  text = text.substr(0, at) + "      model: model.yaml\n";  // the model block ends the file
  std::ofstream(dir / "paper_real_identified.yaml") << text;
  const Scenario nominal = LoadFileOk(Scenarios() / "paper_real.yaml");
  const Scenario identified = LoadFileOk(dir / "paper_real_identified.yaml");
  std::filesystem::remove_all(dir);
  EXPECT_NEAR(identified.vehicles[0].controller.model.mixer.thrust_scale, scale.value, 1e-9);
  const RunMetrics a = ComputeMetrics(RunEpisode(nominal), nominal.metrics);
  const RunMetrics b = ComputeMetrics(RunEpisode(identified), identified.metrics);
  ASSERT_EQ(a.vehicles[0].segments.size(), b.vehicles[0].segments.size());
  for (std::size_t i = 0; i < a.vehicles[0].segments.size(); ++i) {
    const auto& sa = a.vehicles[0].segments[i];
    const auto& sb = b.vehicles[0].segments[i];
    std::printf("%-12s steady_state_px nominal %8.3f  identified %8.3f  (%.1fx)\n", sa.name.c_str(),
                sa.steady_state_px, sb.steady_state_px, sa.steady_state_px / sb.steady_state_px);
    EXPECT_GE(sa.steady_state_px, 10.0 * sb.steady_state_px) << sa.name;
    EXPECT_EQ(sb.features_lost_steps, 0) << sb.name;
  }
}

}  // namespace
}  // namespace servobench::server
