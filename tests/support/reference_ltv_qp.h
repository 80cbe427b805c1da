// Reference solver for the LTV MPC QP of servobench/controllers/ltv_qp.h, for
// tests only: a general-purpose interior-point solve (Ipopt, MUMPS) of the
// problem as LtvQp states it, read from the LtvQp's problem data (stages,
// rows, z0, the L1 prices) and sharing none of its solver.
//
//   min  sum_{k=0}^{N} [1/2 z_k^T Q_k z_k + q_k^T z_k] + sum_{k=0}^{N-1} [1/2 u_k^T R_k u_k + r_k^T u_k]
//        + sum_{soft rows r} rho_r t_r
//   s.t. z_{k+1} = A_k z_k + B_k u_k + c_k,  z_0 given
//        g_r >= 0          (hard rows: the input set (8), the yaw-torque box)
//        g_r + t_r >= 0, t_r >= 0   (soft rows: attitude and image bounds)
// with g_r = sum_j coef_j var[index_j] + constant on z_k or u_k of the row's
// stage, and rho_r the row's weight (else LtvQpOptions::soft_weight). At the
// optimum t_r = max(0, -g_r), so this is the exact-penalty problem with
// slacks. Full space: z_1..z_N, u_0..u_{N-1} and one slack per soft row are
// the variables, the dynamics are equality rows; exact constant Hessian.
// Slow (tens of milliseconds) and allocating; never use it in a controller.
#pragma once

#include <string>
#include <vector>

#include "servobench/controllers/ltv_qp.h"

namespace servobench::testing {

struct ReferenceLtvSolution {
  enum class Status { kSolved, kFailed };
  Status status = Status::kFailed;
  std::vector<controllers::LtvVector> z;  // z_0..z_N
  std::vector<controllers::Input> u;      // u_0..u_{N-1}
  // The cost above with t_r = max(0, -g_r) at (z, u): LtvSolution::objective's definition.
  double objective = 0.0;
  double max_hard_violation = 0.0;  // max over hard rows of max(0, -g_r)
  std::string message;              // Ipopt's return status, or what was wrong with the problem
  int iterations = 0;
};

// Never throws; a malformed problem (non-finite data, a row index out of
// range) is kFailed with a message.
ReferenceLtvSolution SolveReferenceLtvQp(const controllers::LtvQp& qp);

}  // namespace servobench::testing
