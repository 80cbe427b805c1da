// The cost of a controller plugin per control tick: the example law of
// examples/plugin_ibvs_pd called directly (compiled into this benchmark)
// against the same law loaded as a plugin (LoadPlugin, the registry's
// create, and the virtual Controller::Step with the Observation -> law
// conversion the plugin does). Same inputs, four features. Run pinned:
//   taskset -c 0 ./build/bench/plugin_benchmark --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <memory>
#include <stdexcept>
#include <vector>

#include <benchmark/benchmark.h>

#include "ibvs_pd_law.h"
#include "servobench/controllers/controller.h"
#include "servobench/server/plugin/plugin_loader.h"
#include "test_paths.h"

namespace {

namespace ctl = servobench::controllers;

constexpr int kPoints = 4;
constexpr double kX[kPoints] = {-0.115, 0.115, 0.115, -0.115};
constexpr double kY[kPoints] = {-0.115, -0.115, 0.115, 0.115};

void BM_IbvsPdDirect(benchmark::State& st) {
  const ibvs_pd::Gains gains;
  ibvs_pd::Vehicle vehicle;
  const double R_BC[3][3] = {{0, 0, 1}, {-1, 0, 0}, {0, -1, 0}};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) vehicle.R_BC[i][j] = R_BC[i][j];
  ibvs_pd::Point points[kPoints];
  for (int i = 0; i < kPoints; ++i) points[i] = {kX[i] + 0.02, kY[i] - 0.01, 1.6, kX[i], kY[i], true};
  ibvs_pd::State state;
  state.v_W_mps[0] = 0.05;
  ibvs_pd::Output out;
  for (auto _ : st) {
    benchmark::DoNotOptimize(points);
    ibvs_pd::Step(gains, vehicle, points, kPoints, state, out);
    benchmark::DoNotOptimize(out.wrench);
  }
}
BENCHMARK(BM_IbvsPdDirect);

// The example plugin's type, loaded once per process into its own registry.
const ctl::ControllerType& PluginType() {
  static ctl::ControllerRegistry registry;
  static const ctl::ControllerType* type = [] {
    const auto path = servobench::testing::BuildDir() / "examples" / "plugin_ibvs_pd" / "libservobench_ibvs_pd.so";
    const auto loaded = servobench::server::LoadPlugin(path, registry);
    if (!loaded) throw std::runtime_error(loaded.error().message);
    return registry.Find("ibvs_pd");
  }();
  return *type;
}

void BM_IbvsPdPlugin(benchmark::State& st) {
  const ctl::Params params;
  const ctl::VisualServoOptions servo;
  auto created = PluginType().create({params, servo});
  if (!created) {
    st.SkipWithError(created.error().message.c_str());
    return;
  }
  std::unique_ptr<ctl::Controller> controller = std::move(created).value();
  ctl::ControllerSetup setup;
  setup.mount.R_BC << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  setup.num_points = kPoints;
  (void)controller->Reset(setup);
  std::vector<ctl::FeatureSample> features(kPoints);
  std::vector<ctl::FeatureGoal> goal(kPoints);
  for (int i = 0; i < kPoints; ++i) {
    features[i].normalized = {kX[i] + 0.02, kY[i] - 0.01};
    features[i].depth_m = 1.6;
    features[i].valid = true;
    goal[i].s = {kX[i], kY[i]};
  }
  ctl::Observation o;
  o.features = features;
  o.desired = goal;
  o.v_W_mps.x() = 0.05;
  for (auto _ : st) {
    benchmark::DoNotOptimize(features.data());
    const ctl::Command& command = controller->Step(o);
    benchmark::DoNotOptimize(command.value);
  }
}
BENCHMARK(BM_IbvsPdPlugin);

}  // namespace

BENCHMARK_MAIN();
