#include "servobench/controllers/riccati.h"

#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/LU>

namespace servobench::controllers {

double DareRelativeResidual(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                            const Eigen::MatrixXd& R, const Eigen::MatrixXd& P) {
  const Eigen::MatrixXd BtPA = B.transpose() * P * A;
  const Eigen::MatrixXd S = R + B.transpose() * P * B;
  const Eigen::MatrixXd rhs = Q + A.transpose() * P * A - BtPA.transpose() * S.ldlt().solve(BtPA);
  const double scale = std::max(P.norm(), 1e-300);
  return (rhs - P).norm() / scale;
}

DareResult SolveDare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                     const Eigen::MatrixXd& R, int max_iterations, double tolerance) {
  DareResult result;
  const Eigen::Index n = A.rows();
  if (A.cols() != n || B.rows() != n || Q.rows() != n || Q.cols() != n || R.rows() != B.cols() ||
      R.cols() != B.cols()) {
    result.message = "SolveDare: inconsistent dimensions";
    return result;
  }
  Eigen::LLT<Eigen::MatrixXd> r_llt(R);
  if (r_llt.info() != Eigen::Success) {
    result.message = "SolveDare: R is not positive definite";
    return result;
  }
  // SDA: A_k, G_k = B R^-1 B^T, H_k -> P.
  Eigen::MatrixXd Ak = A;
  Eigen::MatrixXd Gk = B * r_llt.solve(B.transpose());
  Eigen::MatrixXd Hk = Q;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  for (int it = 1; it <= max_iterations; ++it) {
    Eigen::PartialPivLU<Eigen::MatrixXd> W(I + Gk * Hk);
    const Eigen::MatrixXd WinvA = W.solve(Ak);          // (I + G H)^-1 A
    const Eigen::MatrixXd WinvG = W.solve(Gk);          // (I + G H)^-1 G
    const Eigen::MatrixXd H_next = Hk + Ak.transpose() * Hk * WinvA;
    Gk = Gk + Ak * WinvG * Ak.transpose();
    Ak = Ak * WinvA;
    const double change = (H_next - Hk).norm() / std::max(H_next.norm(), 1e-300);
    Hk = 0.5 * (H_next + H_next.transpose());
    Gk = 0.5 * (Gk + Gk.transpose()).eval();
    result.iterations = it;
    if (!Hk.allFinite()) {
      result.message = "SolveDare: iteration produced non-finite values (is (A, B) stabilizable?)";
      return result;
    }
    if (change < tolerance) {
      result.status = DareResult::Status::kConverged;
      break;
    }
  }
  if (result.status != DareResult::Status::kConverged) {
    result.status = DareResult::Status::kMaxIterations;
    result.message = "SolveDare: no convergence within max_iterations";
  }
  result.P = Hk;
  const Eigen::MatrixXd S = R + B.transpose() * Hk * B;
  result.K = -S.ldlt().solve(B.transpose() * Hk * A);
  result.relative_residual = DareRelativeResidual(A, B, Q, R, Hk);
  return result;
}

}  // namespace servobench::controllers
