#include "servobench/client/ltv_mpc_bench.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <memory>
#include <random>
#include <sstream>

#include <Eigen/Geometry>

#include "servobench/controllers/discretization.h"

namespace servobench::client {

using controllers::Input;
using controllers::LtvQp;
using controllers::LtvSolution;
using controllers::State;

Status LtvMpcBenchConfig::Validate() const {
  auto err = [](const char* field, const char* range, int value) {
    std::ostringstream os;
    os << field << ": must be " << range << ", got " << value;
    return Error(os.str());
  };
  if (horizon < 1 || horizon > 200) return err("--horizon", "in [1, 200] for ibvs_ltv_mpc", horizon);
  if (seeds < 1 || seeds > 10000) return err("--seeds", "in [1, 10000]", seeds);
  if (steps < 1 || steps > 100000) return err("--steps", "in [1, 100000]", steps);
  if (repeat < 1 || repeat > 1000) return err("--repeat", "in [1, 1000]", repeat);
  return {};
}

std::string_view ToString(LtvBenchCase c) { return c == LtvBenchCase::kLateral ? "lateral" : "fov"; }

namespace {

constexpr double kTargetX = 1.3, kHeight = 1.5, kHalfSide = 0.15;

// The vehicle and camera of the set: the body, the forward camera of the
// benchmarks (camera x = -body y, y = -body z, z = body x), the intrinsics.
controllers::ControllerSetup BaseSetup() {
  controllers::ControllerSetup setup;
  setup.believed = MpcBenchConfig::Vehicle();
  setup.mount.R_BC.col(0) = -Eigen::Vector3d::UnitY();
  setup.mount.R_BC.col(1) = -Eigen::Vector3d::UnitZ();
  setup.mount.R_BC.col(2) = Eigen::Vector3d::UnitX();
  setup.num_points = 4;
  return setup;
}

std::array<Eigen::Vector3d, 4> TargetPoints() {
  return {Eigen::Vector3d(kTargetX, -kHalfSide, kHeight - kHalfSide), Eigen::Vector3d(kTargetX, kHalfSide, kHeight - kHalfSide),
          Eigen::Vector3d(kTargetX, kHalfSide, kHeight + kHalfSide), Eigen::Vector3d(kTargetX, -kHalfSide, kHeight + kHalfSide)};
}

Eigen::Matrix3d RotationWB(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// Exact pinhole projection of the target from the body pose (p_W, rpy).
void Project(const controllers::ControllerSetup& setup, const Eigen::Vector3d& p_W, const Eigen::Vector3d& rpy,
             std::vector<controllers::FeatureSample>& out) {
  const Eigen::Matrix3d R_WB = RotationWB(rpy);
  const Eigen::Matrix3d R_WC = R_WB * setup.mount.R_BC;
  const Eigen::Vector3d p_WC = p_W + R_WB * setup.mount.p_BC_m;
  const controllers::PinholeIntrinsics& in = setup.intrinsics;
  const auto points = TargetPoints();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d c = R_WC.transpose() * (points[i] - p_WC);
    controllers::FeatureSample& f = out[i];
    f.depth_m = c.z();
    f.normalized = c.z() > 1e-3 ? Eigen::Vector2d(c.head<2>() / c.z()) : Eigen::Vector2d::Zero();
    f.pixel_px = {in.fx_px * f.normalized.x() + in.cx_px, in.fy_px * f.normalized.y() + in.cy_px};
    f.valid = c.z() > 1e-3 && f.pixel_px.x() >= 0.0 && f.pixel_px.x() <= in.width_px && f.pixel_px.y() >= 0.0 &&
              f.pixel_px.y() <= in.height_px;
  }
}

// One closed loop of the set: its start, goal pose and gain.
struct Episode {
  Eigen::Vector3d start_W, goal_W;
  double gain = 0.5;
};

Episode MakeEpisode(LtvBenchCase c, int seed) {
  std::mt19937_64 rng(static_cast<uint64_t>(seed) + (c == LtvBenchCase::kFov ? 1000003u : 0u));
  auto uniform = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
  Episode e;
  if (c == LtvBenchCase::kLateral) {
    e.start_W = {0.0, 0.0, kHeight};
    e.goal_W = e.start_W + Eigen::Vector3d(uniform(-0.5, 0.2), uniform(-0.5, 0.5), uniform(-0.5, 0.5));
  } else {
    e.start_W = {kTargetX - 1.0, 0.0, kHeight};
    e.goal_W = {kTargetX - 0.35, uniform(0.0, 0.1), kHeight};
    e.gain = 1.5;
  }
  return e;
}

double Fingerprint(const controllers::LtvVector& z0) {
  double f = 0.0;
  for (int i = 0; i < z0.size(); ++i) f += (i + 1) * z0[i];
  return f;
}

struct LoopContext {
  const LtvMpcBenchConfig& config;
  const controllers::DiscreteLinearModel& plant;
  std::vector<LtvMpcBenchRecord>& records;
  bool first_repeat;
  const std::function<void(int, const LtvQp&)>& on_qp;
};

double SolveTimed(LtvQp& qp) {
  const auto start = std::chrono::steady_clock::now();
  qp.Solve();
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
}

// One closed loop: `steps` ticks of the controller on the linear plant; each
// tick's QP re-solved (timed) by a copy with the tick's warm start.
Status RunEpisode(LoopContext& ctx, LtvBenchCase c, int seed, int first_index) {
  const Episode ep = MakeEpisode(c, seed);
  controllers::ControllerSetup setup = BaseSetup();
  std::vector<controllers::FeatureSample> frame(4);
  Project(setup, ep.goal_W, Eigen::Vector3d::Zero(), frame);
  for (const auto& f : frame) setup.goal.push_back({f.normalized, f.depth_m});
  controllers::VisualServoOptions servo;
  servo.ibvs.gain = ep.gain;
  servo.believed = setup.believed;
  controllers::LtvMpcOptions options;
  options.horizon = ctx.config.horizon;
  controllers::IbvsLtvMpc controller(options, servo);
  if (Status s = controller.Reset(setup); !s) return s;
  Eigen::Vector3d p_W = ep.start_W;
  State x = State::Zero();
  std::vector<char> warm_start, next_warm_start;
  std::unique_ptr<LtvQp> copy;
  for (int step = 0; step < ctx.config.steps; ++step) {
    Project(setup, p_W, x.segment<3>(3), frame);
    controllers::Observation obs;
    obs.tick = step;
    obs.time_s = step * setup.control_period_s;
    obs.features = frame;
    obs.desired = setup.goal;
    obs.goal_changed = step == 0;
    obs.p_W_m = p_W;
    obs.v_W_mps = x.head<3>();
    obs.rpy_rad = x.segment<3>(3);
    obs.omega_B_radps = x.tail<3>();
    // This tick's warm start: what the last Step left for it (Step clears it on a goal change).
    warm_start.swap(next_warm_start);
    if (obs.goal_changed || warm_start.empty()) warm_start.assign(controller.qp()->rows().size(), 0);
    const controllers::Command& cmd = controller.Step(obs);
    const LtvQp& solved = *controller.qp();
    if (copy) {
      *copy = solved;
    } else {
      copy = std::make_unique<LtvQp>(solved);
    }
    next_warm_start = copy->initial_elastic();
    copy->initial_elastic() = warm_start;
    const double qp_us = SolveTimed(*copy);
    const LtvSolution& sol = copy->solution();
    LtvMpcBenchRecord& rec = ctx.records[static_cast<std::size_t>(first_index + step)];
    if (ctx.first_repeat) {
      rec.bench_case = c, rec.seed = seed, rec.step = step;
      rec.z0_fingerprint = Fingerprint(copy->z0());
      rec.status = sol.status;
      rec.iterations = sol.iterations;
      rec.u0 = sol.u[0];
      rec.objective = sol.objective;
      rec.fov_active = controller.report().fov_active;
      rec.same_as_controller = sol.u[0] == solved.solution().u[0] && sol.objective == solved.solution().objective;
      rec.qp_us = qp_us;
      rec.tick_us = controller.report().solve_us;
      if (ctx.on_qp) ctx.on_qp(first_index + step, *copy);
    } else {
      rec.qp_us = std::min(rec.qp_us, qp_us);
      rec.tick_us = std::min(rec.tick_us, controller.report().solve_us);
    }
    Input du = cmd.value;
    du[3] -= setup.believed.HoverThrustN();
    p_W += setup.control_period_s * x.head<3>();
    x = ctx.plant.A * x + ctx.plant.B * du;
  }
  return {};
}

LtvMpcBenchReport Summarize(const LtvMpcBenchConfig& config, bool keep_records, std::vector<LtvMpcBenchRecord> records) {
  LtvMpcBenchReport out;
  out.config = config;
  out.solves = static_cast<int>(records.size());
  for (auto s : {LtvSolution::Status::kSolved, LtvSolution::Status::kMaxIterations, LtvSolution::Status::kInfeasible,
                 LtvSolution::Status::kNumericalError})
    out.status_counts[std::string(controllers::ToString(s))] = 0;
  std::vector<double> qp_us, tick_us;
  double iterations = 0.0;
  for (const LtvMpcBenchRecord& r : records) {
    ++out.status_counts[std::string(controllers::ToString(r.status))];
    iterations += r.iterations;
    out.constrained_solves += r.iterations > 0;
    out.fov_active_solves += r.fov_active;
    int bin = 0;
    while (bin + 1 < static_cast<int>(out.iterations_histogram.size()) && r.iterations >= (1 << bin)) ++bin;
    ++out.iterations_histogram[static_cast<std::size_t>(bin)];
    out.mismatches += !r.same_as_controller;
    qp_us.push_back(r.qp_us);
    tick_us.push_back(r.tick_us);
  }
  out.iterations_mean = out.solves > 0 ? iterations / out.solves : 0.0;
  out.qp_us = ComputeStats(std::move(qp_us));
  out.tick_us = ComputeStats(std::move(tick_us));
  if (keep_records) out.records = std::move(records);
  return out;
}

}  // namespace

Result<LtvMpcBenchReport> RunLtvMpcBench(const LtvMpcBenchConfig& config, bool keep_records,
                                         const std::function<void(int, int)>& progress,
                                         const std::function<void(int, const LtvQp&)>& on_qp) {
  if (Status e = config.Validate(); !e) return e.error();
  const controllers::QuadrotorParams params = MpcBenchConfig::Vehicle();
  const auto lin = controllers::LinearizeAtHover(params);
  const controllers::DiscreteLinearModel plant = controllers::DiscretizeZoh(lin.A_c, lin.B_c, 0.01);
  const int per_case = config.seeds * config.steps;
  std::vector<LtvMpcBenchRecord> records(static_cast<std::size_t>(2 * per_case));
  for (int rep = 0; rep < config.repeat; ++rep) {
    LoopContext ctx{config, plant, records, rep == 0, on_qp};
    for (LtvBenchCase c : {LtvBenchCase::kLateral, LtvBenchCase::kFov}) {
      for (int seed = 0; seed < config.seeds; ++seed) {
        const int first = static_cast<int>(c) * per_case + seed * config.steps;
        if (Status s = RunEpisode(ctx, c, seed, first); !s) return s.error();
        if (progress) progress(rep * 2 * per_case + first + config.steps, config.repeat * 2 * per_case);
      }
    }
  }
  return Summarize(config, keep_records, std::move(records));
}

namespace {
nlohmann::json StatsJson(const SolveStats& s) {
  return {{"min", s.min}, {"p50", s.p50}, {"mean", s.mean}, {"p99", s.p99}, {"max", s.max}};
}
}  // namespace

nlohmann::json ToJson(const LtvMpcBenchReport& r) {
  nlohmann::json j;
  j["controller"] = "ibvs_ltv_mpc";
  j["horizon"] = r.config.horizon;
  j["seeds"] = r.config.seeds;
  j["steps"] = r.config.steps;
  j["repeat"] = r.config.repeat;
  j["solves"] = r.solves;
  j["solve_us"] = StatsJson(r.qp_us);
  j["tick_us"] = StatsJson(r.tick_us);
  j["iterations_mean"] = r.iterations_mean;
  j["status_counts"] = r.status_counts;
  j["constrained_solves"] = r.constrained_solves;
  j["fov_active_solves"] = r.fov_active_solves;
  nlohmann::json hist = nlohmann::json::object();
  for (std::size_t b = 0; b < r.iterations_histogram.size(); ++b) {
    const std::string range = b == 0 ? "0"
                              : b + 1 == r.iterations_histogram.size()
                                  ? std::to_string(1 << (b - 1)) + "+"
                                  : std::to_string(1 << (b - 1)) + "-" + std::to_string((1 << b) - 1);
    hist[range] = r.iterations_histogram[b];
  }
  j["iterations_histogram"] = hist;
  j["mismatches"] = r.mismatches;
  return j;
}

}  // namespace servobench::client
