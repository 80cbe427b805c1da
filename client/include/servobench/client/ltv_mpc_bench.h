// `servobench bench mpc --controller ibvs_ltv_mpc`: the standard closed-loop
// solve-time set for the LTV MPC (ltv_mpc.h, ltv_qp.h).
//
// Two cases, each `seeds` closed loops of `steps` ticks of the controller
// (h = 0.01 s, the Sec. IV-A vehicle, a 0.3 m square target 1.3 m ahead of
// the start, the camera looking along body x, fx = fy = 700 px, 1280 x 720):
//   lateral  paper_sim_ltv-like: eta = 0.5, from 1.3 m to a goal pose offset by
//            a seeded draw in x [-0.5, 0.2], y and z [-0.5, 0.5] m;
//   fov      ltv_fov-like: eta = 1.5, from 1.0 m to 0.35 m, left by a seeded
//            draw in [0, 0.1] m: the close approach that makes the image
//            bounds active.
// The plant is the controller's own linear model (the exact ZOH of the hover
// linearisation), with the position integrated from the velocity, and the
// features are the exact pinhole projection of the target from the camera
// pose (a point outside the image or behind the camera is not detected). The
// set is therefore deterministic, and needs no physics engine.
//
// Every tick the QP the controller built is copied and solved once more by a
// separate LtvQp with the tick's warm start (its initial elastic rows): that
// solve alone is timed (the QP), beside the controller's whole tick (roll-out,
// linearisation and the QP). Running the set R times and keeping each solve's
// fastest time removes the host's random stalls, as for ibvs_mpc.
#pragma once

#include <array>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "servobench/client/mpc_bench.h"
#include "servobench/common/result.h"
#include "servobench/controllers/ltv_mpc.h"

namespace servobench::client {

struct LtvMpcBenchConfig {
  int horizon = 20;
  int seeds = 5;    // closed loops per case
  int steps = 300;  // ticks per closed loop
  int repeat = 1;

  [[nodiscard]] Status Validate() const;
};

enum class LtvBenchCase { kLateral = 0, kFov = 1 };
std::string_view ToString(LtvBenchCase c);

struct LtvMpcBenchRecord {  // one solve of the set
  LtvBenchCase bench_case = LtvBenchCase::kLateral;
  int seed = 0, step = 0;
  double z0_fingerprint = 0.0;  // sum_i (i + 1) z0[i]: identifies the QP
  controllers::LtvSolution::Status status = controllers::LtvSolution::Status::kSolved;
  int iterations = 0;
  double qp_us = 0.0;    // the QP solve, fastest of the repeats
  double tick_us = 0.0;  // the controller's whole tick (its StepReport::solve_us), fastest of the repeats
  controllers::Input u0 = controllers::Input::Zero();  // the re-solve's first input (deviation from hover)
  double objective = 0.0;
  bool fov_active = false;  // an image bound in the working set or elastic
  bool same_as_controller = true;  // the re-solve gave the controller's u0 and objective bit for bit
};

struct LtvMpcBenchReport {
  LtvMpcBenchConfig config;
  int solves = 0;
  SolveStats qp_us, tick_us;
  double iterations_mean = 0.0;
  std::map<std::string, int> status_counts;  // every status, zeros included
  int constrained_solves = 0;  // solves that needed active-set iterations
  int fov_active_solves = 0;
  // Solves per range of active-set iterations: bin b holds iterations in
  // [2^(b-1), 2^b) (bin 0: none), the last bin everything from 256 on.
  std::array<int, 10> iterations_histogram{};
  int mismatches = 0;          // re-solves that differ from the controller's solve (expected 0)
  std::vector<LtvMpcBenchRecord> records;  // filled when requested
};

// Runs the set. `progress(done, total)` is called now and then (may be empty);
// `on_qp(index, qp)`, if set, is called once per solve of the first repeat
// with the re-solved QP (problem data, warm start and solution), e.g. to check
// it against a reference solver. Fails naming the option when the
// configuration is invalid.
Result<LtvMpcBenchReport> RunLtvMpcBench(
    const LtvMpcBenchConfig& config, bool keep_records, const std::function<void(int, int)>& progress = {},
    const std::function<void(int, const controllers::LtvQp&)>& on_qp = {});

// The report as JSON: controller, horizon, seeds, steps, repeat, solves,
// solve_us (the QP) and tick_us as {min,p50,mean,p99,max}, iterations_mean,
// status_counts, constrained_solves, fov_active_solves, mismatches.
nlohmann::json ToJson(const LtvMpcBenchReport& report);

}  // namespace servobench::client
