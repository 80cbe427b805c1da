// `bench mpc` and `bench run` (cli_commands.h).
#include "cli_commands.h"

#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "servobench/client/ltv_mpc_bench.h"
#include "servobench/client/mpc_bench.h"
#ifdef SERVOBENCH_HAVE_SERVER
#include "servobench/client/run_command.h"
#endif

namespace servobench::cli {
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
              "iterations = active-set steps per solve (a warm-started row counts as one). Target (N = 20): qp p50 <= 50 us, p99 <= 200 us.\n");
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

}  // namespace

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

#ifdef SERVOBENCH_HAVE_SERVER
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

}  // namespace servobench::cli
