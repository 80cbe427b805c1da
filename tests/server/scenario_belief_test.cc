// Scenario loading, the belief: the believed model defaults to the truth
// (mismatch is an explicit override), model files, and the controller
// options read from the scenario.
#include "servobench/server/scenario/scenario.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <set>
#include <string>
#include <unistd.h>

#include "servobench/physics/attitude.h"
#include "servobench/physics/camera.h"
#include "test_paths.h"

#include "scenario_yaml.h"

namespace servobench::server {
namespace {

using namespace scenario_testing;

// --------------------------------------------------------------- belief

// Model mismatch is written only by overriding controller.model; without it
// the controller believes the truth in every field.
TEST(ScenarioTest, BelievedModelDefaultsToTheTruth) {
  const Scenario s = LoadOk(Minimal(
      "    body: {mass_kg: 1.2, inertia_kgm2: [0.02, 0.03, 0.04]}\n"
      "    rotors: {layout: plus, arm_length_m: 0.2, yaw_moment_per_thrust_m: 0.02, min_thrust_n: 0.5, "
      "max_thrust_n: 7}\n"
      "    camera: {fx_px: 650, cy_px: 350, distortion: [0.1, 0, 0, 0, 0], mount: {rpy_deg: [0, 5, 0]}}\n"));
  const VehicleSpec& v = s.vehicles[0];
  const BelievedModel& b = v.controller.model;
  EXPECT_EQ(b.source, "truth");
  EXPECT_DOUBLE_EQ(b.mass_kg, 1.2);
  EXPECT_TRUE(b.inertia_kgm2.isApprox(Eigen::Vector3d(0.02, 0.03, 0.04)));
  EXPECT_EQ(b.mixer.geometry.layout, physics::RotorLayout::kPlus);
  EXPECT_DOUBLE_EQ(b.mixer.geometry.arm_length_m, 0.2);
  EXPECT_DOUBLE_EQ(b.mixer.geometry.yaw_moment_per_thrust_m, 0.02);
  EXPECT_DOUBLE_EQ(b.mixer.min_rotor_thrust_n, 0.5);
  EXPECT_DOUBLE_EQ(b.mixer.max_rotor_thrust_n, 7.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.fx_px, 650.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.cy_px, 350.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.distortion[0], 0.1);
  EXPECT_TRUE(b.mount.R_BC.isApprox(v.camera.R_BC));
  // The world mixes with the believed geometry; the MPC's limits follow the belief.
  EXPECT_DOUBLE_EQ(v.truth.mixer.geometry.arm_length_m, 0.2);
  EXPECT_DOUBLE_EQ(v.controller.options.mpc.arm_length_m, 0.2);
  EXPECT_DOUBLE_EQ(v.controller.options.mpc.min_thrust_n, 2.0);
  EXPECT_NEAR(v.controller.options.mpc.max_thrust_to_weight, 4 * 7.0 / (1.2 * 9.81), 1e-12);
  EXPECT_DOUBLE_EQ(v.controller.options.pid.arm_length_m, 0.2);
  // Capped at the MPC default when the rotors could do more.
  EXPECT_DOUBLE_EQ(s.vehicles[1].controller.options.mpc.max_thrust_to_weight, 4.0 * 9.0 / (1.5 * 9.81) < 4.0
                                                                          ? 4.0 * 9.0 / (1.5 * 9.81)
                                                                          : 4.0);
}

TEST(ScenarioTest, BelievedModelOverridesWriteMismatch) {
  const Scenario s = LoadOk(Minimal(
      "    controller:\n"
      "      mpc: {max_thrust_to_weight: 3, arm_length_m: 0.22}\n"
      "      model:\n"
      "        mass_kg: 1.73\n"
      "        inertia_kgm2: [0.04, 0.04, 0.1]\n"
      "        rotors: {arm_length_m: 0.3, max_thrust_n: 12}\n"
      "        camera: {fx_px: 710, mount: {position_m: [0.05, 0, 0]}}\n"));
  const VehicleSpec& v = s.vehicles[0];
  const BelievedModel& b = v.controller.model;
  EXPECT_EQ(b.source, "scenario");
  EXPECT_DOUBLE_EQ(b.mass_kg, 1.73);
  EXPECT_DOUBLE_EQ(v.truth.body.mass_kg, 1.5);  // the truth is untouched
  EXPECT_TRUE(b.inertia_kgm2.isApprox(Eigen::Vector3d(0.04, 0.04, 0.1)));  // no triangle check on beliefs
  EXPECT_DOUBLE_EQ(b.mixer.geometry.arm_length_m, 0.3);
  EXPECT_DOUBLE_EQ(v.truth.rotor_geometry.arm_length_m, 0.25);
  EXPECT_DOUBLE_EQ(v.truth.mixer.geometry.arm_length_m, 0.3);
  EXPECT_DOUBLE_EQ(b.mixer.max_rotor_thrust_n, 12.0);
  EXPECT_DOUBLE_EQ(v.truth.rotor.max_thrust_n, 9.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.fx_px, 710.0);
  EXPECT_DOUBLE_EQ(v.camera.intrinsics.fx_px, 700.0);
  EXPECT_TRUE(b.mount.p_BC_m.isApprox(Eigen::Vector3d(0.05, 0, 0)));
  EXPECT_TRUE(v.camera.p_BC_m.isZero());
  // Explicit MPC limits win over the belief-derived defaults.
  EXPECT_DOUBLE_EQ(v.controller.options.mpc.max_thrust_to_weight, 3.0);
  EXPECT_DOUBLE_EQ(v.controller.options.mpc.arm_length_m, 0.22);
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {mass_kg: 5}}\n"))
                .rfind("vehicles[0].controller.model.rotors.max_thrust_n: the believed rotors cannot hover", 0),
            0u);
}

class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("servobench_scenario_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  void Write(const std::string& name, const std::string& text) const { std::ofstream(path_ / name) << text; }
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// Issue 7 writes identified models to files; a scenario refers to one by a
// path relative to the scenario file.
TEST(ScenarioTest, ModelFileIsResolvedRelativeToTheScenario) {
  const TempDir dir;
  std::filesystem::create_directories(dir.path() / "models");
  dir.Write("models/identified.yaml",
            "description: identified from flight 3\nmass_kg: 1.7\ninertia_kgm2: [0.041, 0.039, 0.09]\n"
            "rotors: {max_thrust_n: 11}\n");
  dir.Write("bad.yaml", "mas_kg: 1.7\n");
  dir.Write("scenario.yaml", Minimal("    controller: {model: models/identified.yaml}\n"));
  const ScenarioLoad load = LoadScenarioFile(dir.path() / "scenario.yaml");
  ASSERT_TRUE(load.scenario) << load.error;
  const BelievedModel& b = load.scenario->vehicles[0].controller.model;
  EXPECT_DOUBLE_EQ(b.mass_kg, 1.7);
  EXPECT_TRUE(b.inertia_kgm2.isApprox(Eigen::Vector3d(0.041, 0.039, 0.09)));
  EXPECT_DOUBLE_EQ(b.mixer.max_rotor_thrust_n, 11.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.fx_px, 700.0);  // not in the file: the truth
  EXPECT_EQ(b.source, (dir.path() / "models/identified.yaml").lexically_normal().string());
  EXPECT_EQ(load.scenario->source_path, dir.path() / "scenario.yaml");
  EXPECT_EQ(load.scenario->vehicles[1].controller.model.source, "truth");

  const ScenarioLoad bad = ParseScenario(Minimal("    controller: {model: bad.yaml}\n"), dir.path());
  EXPECT_EQ(bad.error,
            "vehicles[0].controller.model(bad.yaml).mas_kg: unknown key; accepted: description, mass_kg, "
            "inertia_kgm2, rotors, camera, identification");
  const ScenarioLoad missing = ParseScenario(Minimal("    controller: {model: none.yaml}\n"), dir.path());
  EXPECT_EQ(missing.error, "vehicles[0].controller.model: cannot read file '" + (dir.path() / "none.yaml").string() +
                               "': No such file or directory");
}

// A server opens no file a client names: parsed without a file
// directory, a model file name is refused without touching the file system;
// InlineFileReferences gives the self-contained text, which parses to the
// same belief as the scenario with its file.
TEST(ScenarioTest, FileReferencesAreRefusedWithoutADirectoryAndInlinedForIt) {
  const TempDir dir;
  std::filesystem::create_directories(dir.path() / "models");
  dir.Write("models/identified.yaml",
            "description: identified\nmass_kg: 1.7\ninertia_kgm2: [0.041, 0.039, 0.09]\n"
            "rotors: {thrust_scale: 0.97, thrust_offset_n: 0.01, time_constant_s: 0.03}\n"
            "identification: {log: flight.csv}\n");
  const std::string yaml = "# with a model file\n" + Minimal("    controller: {model: models/identified.yaml}\n",
                                                             "    controller: {model: {mass_kg: 1.6}}\n");
  EXPECT_EQ(ParseScenario(yaml).error,
            "vehicles[0].controller.model: expected a map here, got the file name 'models/identified.yaml' (a server "
            "opens no file a client names; `servobench submit` sends model files inline)");
  EXPECT_EQ(ParseScenario(Minimal("    controller: {model: /dev/zero}\n")).error.rfind(
                "vehicles[0].controller.model: expected a map here, got the file name '/dev/zero'", 0),
            0u);

  const InlinedScenario inlined = InlineFileReferences(yaml, dir.path());
  ASSERT_TRUE(inlined.yaml) << inlined.error;
  EXPECT_EQ(inlined.files, 1);
  const ScenarioLoad self_contained = ParseScenario(*inlined.yaml);
  ASSERT_TRUE(self_contained.scenario) << self_contained.error << "\n" << *inlined.yaml;
  const ScenarioLoad with_file = ParseScenario(yaml, dir.path());
  ASSERT_TRUE(with_file.scenario) << with_file.error;
  ASSERT_EQ(self_contained.scenario->vehicles.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const BelievedModel& a = self_contained.scenario->vehicles[i].controller.model;
    const BelievedModel& b = with_file.scenario->vehicles[i].controller.model;
    EXPECT_EQ(a.description, b.description) << i;
    EXPECT_EQ(a.mass_kg, b.mass_kg) << i;
    EXPECT_EQ(a.inertia_kgm2, b.inertia_kgm2) << i;
    EXPECT_EQ(a.mixer.thrust_scale, b.mixer.thrust_scale) << i;
    EXPECT_EQ(a.mixer.thrust_offset_n, b.mixer.thrust_offset_n) << i;
    EXPECT_EQ(a.rotor_time_constant_s, b.rotor_time_constant_s) << i;
  }
  EXPECT_DOUBLE_EQ(self_contained.scenario->vehicles[0].controller.model.mixer.thrust_scale, 0.97);
  EXPECT_DOUBLE_EQ(self_contained.scenario->vehicles[1].controller.model.mass_kg, 1.6);

  // Without references the text comes back as written, comments and all.
  const std::string plain = "# no files\n" + Minimal();
  const InlinedScenario same = InlineFileReferences(plain, dir.path());
  ASSERT_TRUE(same.yaml);
  EXPECT_EQ(same.files, 0);
  EXPECT_EQ(*same.yaml, plain);
  // A file that cannot be read names the entry and the path.
  const InlinedScenario missing = InlineFileReferences(Minimal("", "    controller: {model: none.yaml}\n"), dir.path());
  EXPECT_FALSE(missing.yaml);
  EXPECT_EQ(missing.error, "vehicles[1].controller.model: cannot read file '" + (dir.path() / "none.yaml").string() +
                               "': No such file or directory");
  dir.Write("list.yaml", "[1, 2]\n");
  EXPECT_EQ(InlineFileReferences(Minimal("    controller: {model: list.yaml}\n"), dir.path()).error,
            "vehicles[0].controller.model: model file '" + (dir.path() / "list.yaml").string() +
                "' must hold a map, got a list");
}

// Issue 7: the file `servobench identify` writes (contract: thrust mapping,
// rotor lag, provenance) is accepted as a model, and its believed thrust
// mapping reaches the mixer; without it the belief stays 1:1 whatever the truth.
TEST(ScenarioTest, IdentifiedModelFileSetsTheBelievedThrustMapping) {
  const TempDir dir;
  dir.Write("model.yaml",
            "description: identified by servobench identify from flights/excitation.csv\n"
            "mass_kg: 1.73\n"
            "inertia_kgm2: [0.0451, 0.0439, 0.0881]\n"
            "rotors:\n"
            "  thrust_scale: 0.9702\n"
            "  thrust_offset_n: 0.001\n"
            "  time_constant_s: 0.0301\n"
            "  yaw_moment_per_thrust_m: 0.016\n"
            "identification:\n"
            "  log: flights/excitation.csv\n"
            "  parameters: {thrust_scale: {value: 0.9702, std: 0.0004, identifiable: true}}\n"
            "  validation: {segment_s: [48, 60], r2_specific_force: 0.99}\n");
  dir.Write("scenario.yaml", Minimal("    rotors: {thrust_scale: 0.97, max_thrust_n: 9}\n"
                                     "    controller: {model: model.yaml}\n",
                                     "    rotors: {thrust_scale: 0.97}\n"));
  const ScenarioLoad load = LoadScenarioFile(dir.path() / "scenario.yaml");
  ASSERT_TRUE(load.scenario) << load.error;
  const VehicleSpec& v = load.scenario->vehicles[0];
  EXPECT_EQ(v.controller.model.description, "identified by servobench identify from flights/excitation.csv");
  EXPECT_DOUBLE_EQ(v.controller.model.mixer.thrust_scale, 0.9702);
  EXPECT_DOUBLE_EQ(v.controller.model.mixer.thrust_offset_n, 0.001);
  EXPECT_DOUBLE_EQ(v.truth.mixer.thrust_scale, 0.9702);  // the world's mixer inverts the belief
  ASSERT_TRUE(v.controller.model.rotor_time_constant_s.has_value());
  EXPECT_DOUBLE_EQ(*v.controller.model.rotor_time_constant_s, 0.0301);
  EXPECT_DOUBLE_EQ(v.truth.rotor.thrust_scale, 0.97);
  // No model: the belief is 1:1, not the truth's 0.97.
  const VehicleSpec& w = load.scenario->vehicles[1];
  EXPECT_DOUBLE_EQ(w.truth.rotor.thrust_scale, 0.97);
  EXPECT_DOUBLE_EQ(w.controller.model.mixer.thrust_scale, 1.0);
  EXPECT_DOUBLE_EQ(w.controller.model.mixer.thrust_offset_n, 0.0);
  EXPECT_FALSE(w.controller.model.rotor_time_constant_s.has_value());
}

TEST(ScenarioTest, ImplausibleBelievedThrustMappingIsAnErrorNamingTheField) {
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {rotors: {thrust_scale: 0.1}}}\n")),
            "vehicles[0].controller.model.rotors.thrust_scale: must be in (0.2, 5], got 0.1");
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {rotors: {thrust_scale: 6}}}\n")),
            "vehicles[0].controller.model.rotors.thrust_scale: must be in (0.2, 5], got 6");
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {rotors: {thrust_offset_n: -12}}}\n")),
            "vehicles[0].controller.model.rotors.thrust_offset_n: must be finite with |offset| < "
            "max_rotor_thrust_n = 9, got -12");
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {rotors: {time_constant_s: -0.01}}}\n")),
            "vehicles[0].controller.model.rotors.time_constant_s: must be in [0, 1], got -0.01");
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {identification: 3}}\n")),
            "vehicles[0].controller.model.identification: expected a map (provenance of an identified model), "
            "got '3'");
}

// The offset-free MPC and the excitation are controller options with
// strict ranges, like every other option.
TEST(ScenarioTest, OffsetFreeAndExcitationOptionsAreParsedAndChecked) {
  const Scenario s = LoadOk(Minimal(
      "    controller:\n"
      "      type: ibvs_mpc_offset_free\n"
      "      offset_free: {observer_time_constant_s: 0.5, max_disturbance_mps2: 2}\n"
      "      excitation: {torque_rms_nm: [0.03, 0.03, 0.01], thrust_rms_n: 0.8, min_frequency_hz: 0.3,\n"
      "                   max_frequency_hz: 6, components: 5, start_s: 2, end_s: 40, ramp_s: 1.5}\n"));
  const ControllerSpec& c = s.vehicles[0].controller;
  EXPECT_EQ(c.options.type, controllers::VisualServoType::kIbvsMpcOffsetFree);
  EXPECT_DOUBLE_EQ(c.options.offset_free.observer_time_constant_s, 0.5);
  EXPECT_DOUBLE_EQ(c.options.offset_free.max_disturbance_mps2, 2.0);
  ASSERT_TRUE(c.excitation.has_value());
  EXPECT_TRUE(c.excitation->torque_rms_nm.isApprox(Eigen::Vector3d(0.03, 0.03, 0.01)));
  EXPECT_DOUBLE_EQ(c.excitation->thrust_rms_n, 0.8);
  EXPECT_EQ(c.excitation->components, 5);
  EXPECT_DOUBLE_EQ(c.excitation->end_s, 40.0);
  EXPECT_FALSE(s.vehicles[1].controller.excitation.has_value());

  EXPECT_EQ(LoadError(Minimal("    controller: {offset_free: {observer_time_constant_s: 0.5}}\n")),
            "vehicles[0].controller.offset_free: only for type ibvs_mpc_offset_free");
  EXPECT_EQ(LoadError(Minimal("    controller: {type: ibvs_mpc_offset_free, offset_free: "
                              "{observer_time_constant_s: 0.01}}\n")),
            "vehicles[0].controller.offset_free.observer_time_constant_s: must be in [2 h = 0.02, 100] s, got 0.01");
  EXPECT_EQ(LoadError(Minimal("    controller: {excitation: {max_frequency_hz: 40}}\n")),
            "vehicles[0].controller.excitation.max_frequency_hz: must be in (min_frequency_hz = 0.2, 25] (a quarter "
            "of the control rate), got 40");
  EXPECT_EQ(LoadError(Minimal("    controller: {excitation: {torque_rms_nm: [0.1, -1, 0]}}\n")),
            "vehicles[0].controller.excitation.torque_rms_nm[1]: must be >= 0, got -1");
  EXPECT_EQ(LoadError(Minimal("    controller: {excitation: {start_s: 10, end_s: 11, ramp_s: 1}}\n")),
            "vehicles[0].controller.excitation.ramp_s: must be <= (end_s - start_s) / 2, got 1");
  EXPECT_EQ(LoadError(Minimal("    controller: {excitation: {amplitude: 1}}\n")).substr(0, 52),
            "vehicles[0].controller.excitation.amplitude: unknown");
}

TEST(ScenarioTest, UnreadableScenarioFileIsAnErrorNamingThePath) {
  const ScenarioLoad load = LoadScenarioFile("/nonexistent/servobench.yaml");
  EXPECT_FALSE(load.scenario);
  EXPECT_EQ(load.error, "/nonexistent/servobench.yaml: cannot read file: No such file or directory");
}


}  // namespace
}  // namespace servobench::server
