// Remote controllers in lockstep on loopback (server/PROTOCOL.md, "Remote
// controllers"): control ticks per second of a servobench-server (in this
// process, its own threads) driven by the C++ client (FlyRemote), one
// observe and one command line per tick.
//   BM_LockstepHover/1    paper_sim's vehicle, a controller that only returns
//                         the hover wrench: the cost of the lockstep itself
//                         (target: >= 20000 ticks/s on an idle 2-core machine)
//   BM_LockstepHover/100  swarm_100 (100 remote vehicles, one message each
//                         way per tick for all of them)
//   BM_LockstepIbvsMpc/1  paper_sim with ibvs_mpc on the client side
// Run pinned, with repetitions, on an otherwise idle machine:
//   ./build/bench/lockstep_benchmark --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <unistd.h>

#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>

#include "servobench/client/fly.h"
#include "servobench/server/scenario/text_file.h"
#include "servobench/server/service/service.h"
#include "test_paths.h"

namespace {

namespace ctl = servobench::controllers;
using servobench::client::FlyVehicle;

// The hover wrench, whatever it sees: what the lockstep costs without a law.
class Hover final : public ctl::Controller {
 public:
  servobench::Status Reset(const ctl::ControllerSetup& setup) override {
    command_.value = {0.0, 0.0, 0.0, setup.believed.mass_kg * setup.believed.gravity_mps2};
    return {};
  }
  const ctl::Command& Step(const ctl::Observation&) override { return command_; }

 private:
  ctl::Command command_;
};

// A service on a free loopback port for the whole run.
class Server {
 public:
  Server() {
    dir_ = std::filesystem::temp_directory_path() / ("servobench_lockstep_bench_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    servobench::server::ServiceOptions options;
    options.port = 0;
    options.workers = 1;
    options.data_dir = dir_;
    service_ = std::make_unique<servobench::server::Service>(options);
    if (const servobench::Status s = service_->Start(); !s) throw std::runtime_error(s.error().message);
    thread_ = std::thread([this] { service_->Run(); });
  }
  ~Server() {
    service_->Stop();
    thread_.join();
    service_.reset();
    std::filesystem::remove_all(dir_);
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(service_->port()); }

 private:
  std::filesystem::path dir_;
  std::unique_ptr<servobench::server::Service> service_;
  std::thread thread_;
};

Server& TheServer() {
  static Server server;
  return server;
}

// A shipped scenario with every `type: ibvs_mpc` vehicle remote at the
// wrench level and every segment `segment_s` long.
std::string RemoteScenario(const std::string& name, double segment_s) {
  const auto text = servobench::server::ReadTextFile(servobench::testing::SourceDir() / "scenarios" / name);
  if (!text) throw std::runtime_error("cannot read scenarios/" + name + ": " + text.error().message);
  std::istringstream in(*text);
  std::string out;
  for (std::string line; std::getline(in, line);) {
    const auto type = line.find("type: ibvs_mpc");
    if (type != std::string::npos && line.find_first_not_of(' ') == type) {
      line = line.substr(0, type) + "type: remote\n" + line.substr(0, type) + "command: wrench";
    }
    const auto duration = line.find("duration_s: ");
    if (duration != std::string::npos) {
      const auto end = line.find(',', duration);
      line = line.substr(0, duration) + "duration_s: " + std::to_string(segment_s) + line.substr(end);
    }
    out += line + "\n";
  }
  return out;
}

void Fly(benchmark::State& state, const std::string& scenario, const servobench::client::ControllerFactory& factory) {
  servobench::client::RemoteOptions options;
  options.server = TheServer().address();
  double ticks = 0.0;
  for (auto _ : state) {
    const servobench::Result<std::string> metrics = servobench::client::FlyRemote(options, scenario, factory);
    if (!metrics) {
      state.SkipWithError(metrics.error().message.c_str());
      return;
    }
    ticks += nlohmann::json::parse(*metrics)["sim_time_s"].get<double>() / 0.01;  // both scenarios run at 100 Hz
  }
  state.counters["ticks_per_s"] = benchmark::Counter(ticks, benchmark::Counter::kIsRate);
}

void BM_LockstepHover(benchmark::State& state) {
  const bool swarm = state.range(0) == 100;
  // paper_sim: 4 x 2.5 s = 1000 ticks; swarm_100: 4 x 0.25 s = 100 ticks of 100 vehicles.
  static const std::string one = RemoteScenario("paper_sim.yaml", 2.5);
  static const std::string hundred = RemoteScenario("swarm_100.yaml", 0.25);
  Fly(state, swarm ? hundred : one,
      [](const FlyVehicle&) -> servobench::Result<std::unique_ptr<ctl::Controller>> {
        return std::unique_ptr<ctl::Controller>(std::make_unique<Hover>());
      });
}

void BM_LockstepIbvsMpc(benchmark::State& state) {
  static const std::string one = RemoteScenario("paper_sim.yaml", 2.5);
  const auto factory = servobench::client::RegistryControllerFactory("ibvs_mpc", ctl::Params());
  if (!factory) {
    state.SkipWithError(factory.error().message.c_str());
    return;
  }
  Fly(state, one, *factory);
}

BENCHMARK(BM_LockstepHover)->Arg(1)->Arg(100)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_LockstepIbvsMpc)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
