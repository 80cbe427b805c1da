// Reference solver for the MPC QP of servobench/controllers/mpc_qp.h, for
// tests only: a general-purpose interior-point solve (Ipopt, MUMPS) of the
// same problem, sharing nothing with the structured solver but the option
// struct. Slow (milliseconds) and allocating; never use it in a controller.
//
//   min  sum_{k=0}^{N-1} (x_k - r_k)^T Q_x (x_k - r_k) + du_k^T Q_u du_k
//        + (x_N - r_N)^T Q_f (x_N - r_N)   [+ rho ||x_N - r_N||_1 for kSoft]
//   s.t. x_{k+1} = A x_k + B du_k, x_0 given
//        |x_k[3]|, |x_k[4]| <= tilt_limit_rad, |x_k[5]| <= yaw_limit_rad,  k = 1..N
//        min_thrust_n <= m g + du_k[3] <= max_thrust_to_weight m g,       k = 0..N-1
//        |du_k[0]|, |du_k[1]| <= (m g + du_k[3]) arm_length_m / 4
//        |du_k[2]| <= yaw_torque_limit_nm
//        x_N = r_N                                     only for kEquality
//
// Q_x = diag(q_x), Q_u = diag(q_u), rho = soft_terminal_weight; the cost has
// no factor 1/2. Formulation: full space (x_1..x_N, du_0..du_{N-1} and, for
// kSoft, 9 slacks s >= |x_N - r_N| with cost rho sum(s) are the variables,
// the dynamics are equality rows), exact constant Hessian, tolerances as
// tight as Ipopt reaches (see reference_qp.cc). Of MpcOptions only the
// problem data are read (horizon, weights, limits, terminal, rho); the
// active-set settings (max_iterations, feasibility_tolerance, warm_start)
// are ignored.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "servobench/controllers/mpc_qp.h"

namespace servobench::testing {

struct ReferenceQpProblem {
  Eigen::Matrix<double, 9, 9> A;
  Eigen::Matrix<double, 9, 4> B;
  Eigen::Matrix<double, 9, 9> Q_f;  // symmetric; used as (Q_f + Q_f^T) / 2
  double hover_thrust_n = 0.0;      // m g
  servobench::controllers::MpcOptions options;
  Eigen::Matrix<double, 9, 1> x0;
  std::vector<Eigen::Matrix<double, 9, 1>> x_ref;  // size 1 (held over the horizon) or N + 1 (r_0..r_N)
};

struct ReferenceQpSolution {
  enum class Status { kSolved, kInfeasible, kFailed };
  Status status = Status::kFailed;
  std::vector<Eigen::Matrix<double, 9, 1>> x;   // x_0..x_N (N + 1); Ipopt's last iterate unless kSolved
  std::vector<Eigen::Matrix<double, 4, 1>> du;  // du_0..du_{N-1} (N)
  double objective = 0.0;  // cost above (with the k = 0 term and, for kSoft, rho ||x_N - r_N||_1) at x, du
  std::string message;     // Ipopt's return status, or what was wrong with the problem
  int iterations = 0;      // Ipopt iterations
};

// Never throws; a malformed problem (horizon < 1, wrong x_ref size,
// non-finite data) is kFailed with a message.
ReferenceQpSolution SolveReferenceQp(const ReferenceQpProblem& problem);

}  // namespace servobench::testing
