// LoadPlugin and LoadPluginDir (server/plugin/plugin_loader.h) in-process:
// the example plugin and the test plugins of tests/plugin/plugins/, each
// failure with its exact message. This executable is a plugin host
// (servobench_plugin_host), as servobench and servobench-server are.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "files.h"
#include "ibvs_pd_law.h"
#include "servobench/controllers/controller.h"
#include "servobench/controllers/plugin.h"
#include "servobench/server/plugin/plugin_loader.h"
#include "test_paths.h"

namespace servobench {
namespace {

namespace fs = std::filesystem;
namespace ctl = servobench::controllers;
using server::LoadedPlugin;
using server::LoadPlugin;
using server::LoadPluginDir;
using testing::FreshDir;

fs::path ExamplePlugin() { return testing::BuildDir() / "examples" / "plugin_ibvs_pd" / "libservobench_ibvs_pd.so"; }
fs::path TestPlugin(const std::string& name) { return testing::BuildDir() / "tests" / "plugin" / "plugins" / ("lib" + name + ".so"); }

// A registry with the built-ins, as Global() starts.
std::unique_ptr<ctl::ControllerRegistry> WithBuiltins() {
  auto registry = std::make_unique<ctl::ControllerRegistry>();
  for (ctl::ControllerType& t : ctl::BuiltinControllerTypes()) EXPECT_TRUE(registry->Register(std::move(t)).ok());
  return registry;
}

std::string LoadError(const fs::path& path, ctl::ControllerRegistry& registry) {
  const Result<LoadedPlugin> loaded = LoadPlugin(path, registry);
  EXPECT_FALSE(loaded.ok()) << path << " loaded";
  return loaded ? std::string() : loaded.error().message;
}

std::string Prefix(const fs::path& path) { return path.string() + ": registering its controller types: "; }

ctl::Params Map(std::vector<std::pair<std::string, ctl::Params>> entries) { return ctl::Params::Map(std::move(entries)); }
ctl::Params Scalar(const std::string& text) { return ctl::Params::Scalar(text); }

TEST(PluginLoader, LoadsTheExamplePlugin) {
  auto registry = WithBuiltins();
  const Result<LoadedPlugin> loaded = LoadPlugin(ExamplePlugin(), *registry);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  EXPECT_EQ(loaded->path, ExamplePlugin());
  EXPECT_EQ(loaded->types, std::vector<std::string>{"ibvs_pd"});
  const ctl::ControllerType* type = registry->Find("ibvs_pd");
  ASSERT_NE(type, nullptr);
  EXPECT_EQ(type->level, ctl::CommandLevel::kWrench);
  EXPECT_EQ(type->summary.rfind("example plugin: IBVS velocity law", 0), 0u) << type->summary;
  EXPECT_EQ(registry->Names(),
            (std::vector<std::string>{"ibvs_ltv_mpc", "ibvs_mpc", "ibvs_mpc_offset_free", "ibvs_pd", "ibvs_pid"}));
}

TEST(PluginLoader, TheExampleValidatesItsParamsNamingTheField) {
  ctl::ControllerRegistry registry;
  ASSERT_TRUE(LoadPlugin(ExamplePlugin(), registry).ok());
  const ctl::ControllerType& type = *registry.Find("ibvs_pd");
  ASSERT_TRUE(type.validate);
  EXPECT_TRUE(type.validate(ctl::Params()).ok());
  EXPECT_TRUE(type.validate(Map({{"gain", Scalar("1.5")}, {"max_tilt_deg", Scalar("30")}})).ok());
  auto error = [&type](const ctl::Params& params) {
    const Status s = type.validate(params);
    return s ? std::string("(accepted)") : s.error().message;
  };
  EXPECT_EQ(error(Map({{"gain", Scalar("-1")}})), "gain: must be > 0, got -1");
  EXPECT_EQ(error(Map({{"kv", Scalar("0")}})), "kv: must be > 0, got 0");
  EXPECT_EQ(error(Map({{"max_tilt_deg", Scalar("75")}})), "max_tilt_deg: must be in [1, 60], got 75");
  EXPECT_EQ(error(Map({{"max_speed_mps", Scalar("fast")}})), "max_speed_mps: expected a number, got 'fast'");
  EXPECT_EQ(error(Map({{"kp_att", ctl::Params::List({Scalar("1"), Scalar("-2"), Scalar("3")})}})),
            "kp_att[1]: must be > 0, got -2");
  EXPECT_EQ(error(Map({{"kd_att", ctl::Params::List({Scalar("1"), Scalar("2")})}})),
            "kd_att: expected a list of 3 numbers, got 2 elements");
  EXPECT_EQ(error(Map({{"gian", Scalar("1")}})),
            "gian: unknown key; accepted: gain, kv, kp_att, kd_att, max_tilt_deg, max_speed_mps");
}

// The plugin's Step (through the registry and the virtual interface) gives
// exactly what the law gives when called directly with the same numbers.
TEST(PluginLoader, TheExampleCommandsExactlyWhatItsLawComputes) {
  ctl::ControllerRegistry registry;
  ASSERT_TRUE(LoadPlugin(ExamplePlugin(), registry).ok());
  const ctl::Params params = Map({{"gain", Scalar("0.7")}, {"kv", Scalar("2.5")}, {"max_speed_mps", Scalar("0.01")}});
  const ctl::VisualServoOptions servo;
  Result<std::unique_ptr<ctl::Controller>> created = registry.Find("ibvs_pd")->create({params, servo});
  ASSERT_TRUE(created.ok()) << created.error().message;
  ctl::Controller& controller = *created.value();

  ctl::ControllerSetup setup;
  setup.believed.mass_kg = 1.7;
  setup.believed.inertia_kgm2 = {0.03, 0.04, 0.09};
  setup.mount.R_BC << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // forward-looking
  setup.num_points = 4;
  ASSERT_TRUE(controller.Reset(setup).ok());

  std::vector<ctl::FeatureSample> features(4);
  std::vector<ctl::FeatureGoal> goal(4);
  const double xs[4] = {-0.12, 0.13, 0.11, -0.1}, ys[4] = {-0.1, -0.11, 0.12, 0.13};
  for (int i = 0; i < 4; ++i) {
    features[i].normalized = {xs[i] + 0.03, ys[i] - 0.02};
    features[i].depth_m = 1.6 + 0.05 * i;
    features[i].valid = true;
    goal[i].s = {xs[i], ys[i]};
  }
  ctl::Observation o;
  o.features = features;
  o.desired = goal;
  o.v_W_mps = {0.1, -0.05, 0.02};
  o.q_WB = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()));
  o.rpy_rad = {0.0, 0.05, 0.3};
  o.omega_B_radps = {0.01, -0.02, 0.03};
  o.goal_yaw_rad = 0.25;
  const ctl::Command command = controller.Step(o);

  ibvs_pd::Gains gains;
  gains.gain = 0.7;
  gains.kv = 2.5;
  gains.max_speed_mps = 0.01;
  ibvs_pd::Vehicle vehicle;
  vehicle.mass_kg = 1.7;
  vehicle.inertia_kgm2[0] = 0.03;
  vehicle.inertia_kgm2[1] = 0.04;
  vehicle.inertia_kgm2[2] = 0.09;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) vehicle.R_BC[i][j] = setup.mount.R_BC(i, j);
  ibvs_pd::Point points[4];
  for (int i = 0; i < 4; ++i) {
    points[i] = {features[i].normalized.x(), features[i].normalized.y(), features[i].depth_m, xs[i], ys[i], true};
  }
  ibvs_pd::State state;
  for (int i = 0; i < 3; ++i) {
    state.v_W_mps[i] = o.v_W_mps[i];
    state.rpy_rad[i] = o.rpy_rad[i];
    state.omega_B_radps[i] = o.omega_B_radps[i];
  }
  state.q_WB[0] = o.q_WB.w();
  state.q_WB[1] = o.q_WB.x();
  state.q_WB[2] = o.q_WB.y();
  state.q_WB[3] = o.q_WB.z();
  state.goal_yaw_rad = 0.25;
  ibvs_pd::Output direct;
  ibvs_pd::Step(gains, vehicle, points, 4, state, direct);

  ASSERT_TRUE(direct.servoing);
  EXPECT_EQ(command.level, ctl::CommandLevel::kWrench);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(std::memcmp(&command.value[i], &direct.wrench[i], sizeof(double)), 0)
        << i << ": " << command.value[i] << " vs " << direct.wrench[i];
  }
  const ctl::StepReport& report = controller.report();
  EXPECT_EQ(report.num_features, 4);
  EXPECT_FALSE(report.features_lost);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(report.v_c[i], direct.v_c[i]) << i;
  EXPECT_NEAR(report.v_ref_W_mps.norm(), 0.01, 1e-15);  // clipped to max_speed_mps
}

TEST(PluginLoader, MissingFile) {
  ctl::ControllerRegistry registry;
  const fs::path missing = FreshDir("loader_missing") / "nope.so";
  EXPECT_EQ(LoadError(missing, registry), missing.string() + ": no such file");
  const fs::path dir = FreshDir("loader_dir_as_file", true);
  EXPECT_EQ(LoadError(dir, registry), dir.string() + ": not a regular file");
}

TEST(PluginLoader, NotASharedLibrary) {
  ctl::ControllerRegistry registry;
  const fs::path text = FreshDir("loader_text", true) / "notes.so";
  std::ofstream(text) << "This is a text file named like a plugin, long enough to be read as an ELF header.\n";
  EXPECT_EQ(LoadError(text, registry),
            text.string() + ": cannot load as a shared library: " + text.string() + ": invalid ELF header");
}

TEST(PluginLoader, SharedLibraryWithoutTheEntryPoints) {
  ctl::ControllerRegistry registry;
  const fs::path lib = TestPlugin("test_not_a_plugin");
  EXPECT_EQ(LoadError(lib, registry),
            lib.string() +
                ": not a servobench plugin: no symbol servobench_plugin_abi_version (a plugin defines its entry points "
                "with SERVOBENCH_PLUGIN(fn), servobench/controllers/plugin.h)");
}

TEST(PluginLoader, WrongAbiVersion) {
  ctl::ControllerRegistry registry;
  const fs::path lib = TestPlugin("test_plugin_abi_999");
  EXPECT_EQ(LoadError(lib, registry), lib.string() + ": plugin ABI version 999, this servobench speaks 3; rebuild the "
                                                     "plugin against this servobench's headers");
  EXPECT_TRUE(registry.Names().empty());
}

TEST(PluginLoader, ForeignBuildSignature) {
  ctl::ControllerRegistry registry;
  const fs::path lib = TestPlugin("test_plugin_foreign_signature");
  EXPECT_EQ(LoadError(lib, registry),
            lib.string() +
                ": built with another compiler, standard library or flags than this servobench (plugin: "
                "test-compiler 0.0; servobench: " +
                ctl::BuildSignature() + "); rebuild the plugin with the same compiler against this servobench's headers");
}

TEST(PluginLoader, BuildSignatureNamesCompilerLibraryAndLayout) {
  const std::string s = ctl::BuildSignature();
  EXPECT_NE(s.find("; eigen 3."), std::string::npos) << s;
  EXPECT_NE(s.find(" Observation "), std::string::npos) << s;
  EXPECT_NE(s.find(" ControllerType "), std::string::npos) << s;
}

TEST(PluginLoader, ReservedTypeName) {
  auto registry = WithBuiltins();
  const fs::path lib = TestPlugin("test_plugin_named_remote");
  EXPECT_EQ(LoadError(lib, *registry),
            Prefix(lib) + "controller type name 'remote' is reserved for controllers driven over the protocol");
}

TEST(PluginLoader, TypeNameOfABuiltin) {
  auto registry = WithBuiltins();
  const fs::path lib = TestPlugin("test_plugin_named_ibvs_mpc");
  EXPECT_EQ(LoadError(lib, *registry), Prefix(lib) + "controller type ibvs_mpc is already registered");
  // The built-in is the one still registered.
  EXPECT_EQ(registry->Find("ibvs_mpc")->level, ctl::CommandLevel::kWrench);
}

TEST(PluginLoader, ThePluginsTypesAreRegisteredAllOrNone) {
  auto registry = WithBuiltins();
  const fs::path lib = TestPlugin("test_plugin_second_ibvs_mpc");
  EXPECT_EQ(LoadError(lib, *registry), Prefix(lib) + "controller type ibvs_mpc is already registered");
  EXPECT_EQ(registry->Find("test_hover"), nullptr) << "the first of its two types was registered";
}

TEST(PluginLoader, SamePluginTwiceOrACopyOfIt) {
  auto registry = WithBuiltins();
  ASSERT_TRUE(LoadPlugin(ExamplePlugin(), *registry).ok());
  EXPECT_EQ(LoadError(ExamplePlugin(), *registry), Prefix(ExamplePlugin()) + "controller type ibvs_pd is already registered");
  const fs::path copy = FreshDir("loader_copy", true) / "libcopy.so";
  fs::copy_file(ExamplePlugin(), copy);
  EXPECT_EQ(LoadError(copy, *registry), Prefix(copy) + "controller type ibvs_pd is already registered");
  // The first load's functions still work (the failed loads unloaded nothing it needs).
  const ctl::VisualServoOptions servo;
  const ctl::Params none;
  EXPECT_TRUE(registry->Find("ibvs_pd")->create({none, servo}).ok());
  EXPECT_FALSE(registry->Find("ibvs_pd")->validate(Map({{"gain", Scalar("-1")}})).ok());
}

TEST(PluginLoader, RegistrationThatRegistersNothingOrThrows) {
  ctl::ControllerRegistry registry;
  const fs::path none = TestPlugin("test_plugin_registers_none");
  EXPECT_EQ(LoadError(none, registry), Prefix(none) + "it registered none");
  const fs::path throws = TestPlugin("test_plugin_throws");
  EXPECT_EQ(LoadError(throws, registry), Prefix(throws) + "the registration function threw: test plugin throws");
  EXPECT_TRUE(registry.Names().empty());
}

TEST(PluginLoader, DirectoryLoadsEverySoInSortedOrder) {
  const fs::path dir = FreshDir("loader_plugin_dir", true);
  fs::copy_file(TestPlugin("test_plugin_hover"), dir / "b_hover.so");
  fs::create_symlink(ExamplePlugin(), dir / "a_ibvs_pd.so");
  std::ofstream(dir / "README.txt") << "not a plugin, not *.so: ignored\n";
  fs::create_directory(dir / "sub.so");  // a directory: ignored
  auto registry = WithBuiltins();
  const Result<std::vector<LoadedPlugin>> loaded = LoadPluginDir(dir, *registry);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  ASSERT_EQ(loaded->size(), 2u);
  EXPECT_EQ((*loaded)[0].path, dir / "a_ibvs_pd.so");
  EXPECT_EQ((*loaded)[0].types, std::vector<std::string>{"ibvs_pd"});
  EXPECT_EQ((*loaded)[1].path, dir / "b_hover.so");
  EXPECT_EQ((*loaded)[1].types, std::vector<std::string>{"test_hover"});
  EXPECT_EQ(registry->Find("test_hover")->level, ctl::CommandLevel::kVelocity);
}

TEST(PluginLoader, DirectoryErrorsNameTheFile) {
  const fs::path dir = FreshDir("loader_bad_dir", true);
  fs::copy_file(TestPlugin("test_plugin_hover"), dir / "a_hover.so");
  fs::copy_file(TestPlugin("test_plugin_abi_999"), dir / "b_abi.so");
  ctl::ControllerRegistry registry;
  const Result<std::vector<LoadedPlugin>> loaded = LoadPluginDir(dir, registry);
  ASSERT_FALSE(loaded.ok());
  EXPECT_EQ(loaded.error().message, (dir / "b_abi.so").string() +
                                        ": plugin ABI version 999, this servobench speaks 3; rebuild the plugin "
                                        "against this servobench's headers");
  EXPECT_NE(registry.Find("test_hover"), nullptr) << "the plugin before the failing one stays loaded";

  const fs::path missing = FreshDir("loader_no_dir");
  EXPECT_EQ(LoadPluginDir(missing, registry).error().message, missing.string() + ": no such directory");
  EXPECT_EQ(LoadPluginDir(dir / "a_hover.so", registry).error().message,
            (dir / "a_hover.so").string() + ": not a directory");
  const fs::path empty = FreshDir("loader_empty_dir", true);
  const Result<std::vector<LoadedPlugin>> nothing = LoadPluginDir(empty, registry);
  ASSERT_TRUE(nothing.ok());
  EXPECT_TRUE(nothing->empty());
}

}  // namespace
}  // namespace servobench
