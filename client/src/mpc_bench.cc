#include "servobench/client/mpc_bench.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>

namespace servobench::client {

using controllers::Input;
using controllers::MpcOptions;
using controllers::MpcQp;
using controllers::MpcSolution;
using controllers::MpcWorkspace;
using controllers::State;

Status MpcBenchConfig::Validate() const {
  auto err = [](const char* field, const char* range, auto value) {
    std::ostringstream os;
    os << field << ": must be " << range << ", got " << value;
    return Error(os.str());
  };
  if (horizon < 1 || horizon > 1000) return err("--horizon", "in [1, 1000]", horizon);
  if (seeds < 1 || seeds > 100000) return err("--seeds", "in [1, 100000]", seeds);
  if (steps < 1 || steps > 1000000) return err("--steps", "in [1, 1000000]", steps);
  if (repeat < 1 || repeat > 1000) return err("--repeat", "in [1, 1000]", repeat);
  if (!(max_velocity_error_mps > 0.0) || !(max_velocity_error_mps <= 100.0))
    return err("max_velocity_error_mps", "in (0, 100]", max_velocity_error_mps);
  return {};
}

controllers::QuadrotorParams MpcBenchConfig::Vehicle() {
  controllers::QuadrotorParams params;
  params.mass_kg = 1.5;
  params.inertia_kgm2 = {0.034, 0.046, 0.098};
  return params;
}

MpcOptions MpcBenchConfig::Options(const MpcBenchConfig& config) {
  MpcOptions options;
  options.horizon = config.horizon;
  options.terminal = config.terminal;
  options.warm_start = config.warm_start;
  options.arm_length_m = 0.25;
  return options;
}

SolveStats ComputeStats(std::vector<double> values) {
  SolveStats s;
  if (values.empty()) return s;
  std::sort(values.begin(), values.end());
  auto quantile = [&](double q) {
    // Nearest-rank on the sorted sample.
    const size_t idx = static_cast<size_t>(std::ceil(q * static_cast<double>(values.size()))) - 1;
    return values[std::min(idx, values.size() - 1)];
  };
  s.min = values.front();
  s.max = values.back();
  s.p50 = quantile(0.50);
  s.p99 = quantile(0.99);
  double sum = 0.0;
  for (double v : values) sum += v;
  s.mean = sum / static_cast<double>(values.size());
  return s;
}

namespace {

// Per solve of the set: the fastest of the repeats and the last repeat's record.
struct ClosedLoopRuns {
  std::vector<double> best_us;
  std::vector<MpcBenchRecord> records;
  int fallbacks = 0;  // of the last repeat
};

ClosedLoopRuns RunClosedLoops(const MpcBenchConfig& config, const controllers::DiscreteLinearModel& model,
                              const MpcQp& qp, const MpcQp& soft_qp,
                              const std::function<void(int, int)>& progress) {
  const int total = config.seeds * config.steps;
  ClosedLoopRuns runs;
  runs.best_us.assign(total, 1e300);
  runs.records.resize(total);
  std::vector<double>& best_us = runs.best_us;
  std::vector<MpcBenchRecord>& records = runs.records;
  int& fallbacks = runs.fallbacks;
  const State hover = State::Zero();
  const std::span<const State> ref(&hover, 1);
  for (int rep = 0; rep < config.repeat; ++rep) {
    fallbacks = 0;
    for (int seed = 0; seed < config.seeds; ++seed) {
      MpcWorkspace ws(qp);
      MpcWorkspace soft_ws(soft_qp);
      std::mt19937_64 rng(static_cast<uint64_t>(seed));
      std::uniform_real_distribution<double> uniform(-config.max_velocity_error_mps, config.max_velocity_error_mps);
      State x = State::Zero();
      for (int i = 0; i < 3; ++i) x[i] = uniform(rng);
      std::vector<Input> plan(config.horizon, Input::Zero());
      int plan_age = config.horizon;  // no plan yet
      for (int step = 0; step < config.steps; ++step) {
        const int idx = seed * config.steps + step;
        const MpcSolution& sol = qp.Solve(x, ref, ws);
        best_us[idx] = std::min(best_us[idx], sol.solve_time_us);
        MpcBenchRecord& rec = records[idx];
        rec.x0 = x;
        rec.status = sol.status;
        rec.iterations = sol.iterations;
        rec.objective = sol.objective;
        Input du;
        if (sol.status == MpcSolution::Status::kSolved) {
          du = sol.du[0];
          std::copy(sol.du.begin(), sol.du.end(), plan.begin());
          plan_age = 0;
        } else {
          ++fallbacks;
          const MpcSolution& fb = soft_qp.Solve(x, ref, soft_ws);
          if (fb.status == MpcSolution::Status::kSolved) {
            du = fb.du[0];
            std::copy(fb.du.begin(), fb.du.end(), plan.begin());
            plan_age = 0;
          } else if (plan_age + 1 < config.horizon) {
            du = plan[++plan_age];
          } else {
            du.setZero();
          }
        }
        rec.du0 = du;
        x = model.A * x + model.B * du;
      }
      if (progress) progress(rep * total + (seed + 1) * config.steps, config.repeat * total);
    }
  }
  return runs;
}

MpcBenchReport Summarize(const MpcBenchConfig& config, bool keep_records, ClosedLoopRuns runs) {
  const int total = config.seeds * config.steps;
  std::vector<double>& best_us = runs.best_us;
  std::vector<MpcBenchRecord>& records = runs.records;
  const int fallbacks = runs.fallbacks;
  MpcBenchReport out;
  out.config = config;
  out.solves = total;
  out.fallbacks = fallbacks;
  for (auto s : {MpcSolution::Status::kSolved, MpcSolution::Status::kMaxIterations,
                 MpcSolution::Status::kInfeasible, MpcSolution::Status::kNumericalError})
    out.status_counts[std::string(controllers::ToString(s))] = 0;
  std::vector<double> feasible, infeasible;
  double iterations = 0.0;
  for (int i = 0; i < total; ++i) {
    records[i].solve_us = best_us[i];
    ++out.status_counts[std::string(controllers::ToString(records[i].status))];
    iterations += records[i].iterations;
    if (records[i].iterations > 0) ++out.constrained_solves;
    if (records[i].status == MpcSolution::Status::kSolved) feasible.push_back(best_us[i]);
    if (records[i].status == MpcSolution::Status::kInfeasible) infeasible.push_back(best_us[i]);
  }
  out.iterations_mean = iterations / total;
  out.solve_us = ComputeStats(best_us);
  out.solve_us_feasible = ComputeStats(feasible);
  out.solve_us_infeasible = ComputeStats(infeasible);
  if (keep_records) out.records = std::move(records);
  return out;
}

}  // namespace

Result<MpcBenchReport> RunMpcBench(const MpcBenchConfig& config, bool keep_records,
                                   const std::function<void(int, int)>& progress) {
  if (Status e = config.Validate(); !e) return e.error();
  const controllers::QuadrotorParams params = MpcBenchConfig::Vehicle();
  const auto lin = controllers::LinearizeAtHover(params);
  const auto model = controllers::DiscretizeZoh(lin.A_c, lin.B_c, 0.01);
  const MpcOptions options = MpcBenchConfig::Options(config);
  auto qp = MpcQp::Create(model, params, options);
  if (!qp) return qp.error();
  MpcOptions soft_options = options;
  soft_options.terminal = controllers::TerminalConstraint::kSoft;
  auto soft_qp = MpcQp::Create(model, params, soft_options);
  if (!soft_qp) return soft_qp.error();
  return Summarize(config, keep_records, RunClosedLoops(config, model, **qp, **soft_qp, progress));
}

namespace {
nlohmann::json StatsJson(const SolveStats& s) {
  return {{"min", s.min}, {"p50", s.p50}, {"mean", s.mean}, {"p99", s.p99}, {"max", s.max}};
}
}  // namespace

nlohmann::json ToJson(const MpcBenchReport& r) {
  nlohmann::json j;
  j["horizon"] = r.config.horizon;
  j["terminal"] = std::string(controllers::ToString(r.config.terminal));
  j["seeds"] = r.config.seeds;
  j["steps"] = r.config.steps;
  j["repeat"] = r.config.repeat;
  j["warm_start"] = r.config.warm_start;
  j["solves"] = r.solves;
  j["solve_us"] = StatsJson(r.solve_us);
  j["iterations_mean"] = r.iterations_mean;
  j["status_counts"] = r.status_counts;
  j["constrained_solves"] = r.constrained_solves;
  j["fallbacks"] = r.fallbacks;
  j["solve_us_feasible"] = StatsJson(r.solve_us_feasible);
  j["solve_us_infeasible"] = StatsJson(r.solve_us_infeasible);
  return j;
}

}  // namespace servobench::client
