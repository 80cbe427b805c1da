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
#include <string>

#include <gtest/gtest.h>

#include "servobench/estimation/flight_log.h"
#include "servobench/estimation/identification.h"
#include "servobench/server/scenario/scenario.h"
#include "files.h"
#include "identification_flight.h"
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

// The contract's model file (what `servobench identify -o` writes).
std::string ModelYaml(const se::IdentificationResult& r, double mass_kg) {
  using se::ParameterId;
  st::ModelFile f;
  f.description = "identified from identify_excitation (identified_closed_loop_test)";
  f.mass_kg = mass_kg;
  f.inertia_kgm2 = st::IdentifiedInertia(r);
  f.thrust_scale = r.at(ParameterId::kThrustScale).value;
  f.thrust_offset_n = r.at(ParameterId::kThrustOffset).value;
  if (r.at(ParameterId::kTimeConstant).identifiable) f.time_constant_s = r.at(ParameterId::kTimeConstant).value;
  if (r.at(ParameterId::kYawMomentPerThrust).identifiable)
    f.yaw_moment_per_thrust_m = r.at(ParameterId::kYawMomentPerThrust).value;
  f.extra = "identification:\n  log: excitation.csv\n";
  return f.Yaml();
}

TEST(IdentifiedClosedLoopTest, IdentifiedModelShrinksPaperRealSteadyStateTenfold) {
  // 1. The identification flight, and its flight log written and read back
  // as `servobench run --log` and `servobench identify` do (the estimator's
  // noisy signals, not the truth).
  const Scenario excitation = LoadFileOk(Scenarios() / "identify_excitation.yaml");
  const std::filesystem::path dir = FreshDir("identified_closed_loop", /*create=*/true);
  const st::LoggedFlight flight = st::FlyAndLog(excitation, dir, "excitation.csv");
  for (const auto& seg : flight.metrics.vehicles[0].segments) EXPECT_EQ(seg.features_lost_steps, 0) << seg.name;

  // 2. Identified with the true mass and the known geometry.
  se::IdentificationOptions options;
  options.mass_kg = 1.73;
  options.geometry.layout = se::RotorLayout::kX;
  options.geometry.arm_length_m = 0.25;
  options.geometry.yaw_moment_per_thrust_m = 0.016;
  const se::IdentificationResult id = se::Identify(flight.log, options);
  ASSERT_TRUE(id.ok()) << id.message;
  st::PrintIdentified(id);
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
  std::ofstream(dir / "paper_real_identified.yaml")
      << st::WithModelFile(ReadText(Scenarios() / "paper_real.yaml"), "model.yaml");
  const Scenario nominal = LoadFileOk(Scenarios() / "paper_real.yaml");
  const Scenario identified = LoadFileOk(dir / "paper_real_identified.yaml");
  std::filesystem::remove_all(dir);
  EXPECT_NEAR(identified.vehicles[0].controller.model.mixer.thrust_scale, scale.value, 1e-9);
  for (const st::SteadyStatePair& p : st::CompareSteadyState(nominal, identified)) {
    std::printf("%-12s steady_state_px nominal %8.3f  identified %8.3f  (%.1fx)\n", p.segment.c_str(), p.nominal_px,
                p.identified_px, p.nominal_px / p.identified_px);
    EXPECT_GE(p.nominal_px, 10.0 * p.identified_px) << p.segment;
    EXPECT_EQ(p.identified_features_lost_steps, 0) << p.segment;
  }
}

}  // namespace
}  // namespace servobench::server
