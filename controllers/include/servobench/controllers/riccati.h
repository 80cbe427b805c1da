// Discrete algebraic Riccati equation, Eq. (26) of the paper:
//
//   P = Q + A^T P A - (B^T P A)^T (R + B^T P B)^-1 (B^T P A)
//
// P is the terminal weight Q_f of the MPC (the infinite-horizon cost-to-go of
// the LQR), K = -(R + B^T P B)^-1 B^T P A its gain.
//
// Method: the structured doubling algorithm (SDA; Chu, Fan, Lin 2005), which
// converges quadratically, instead of iterating (26) itself, which converges
// only linearly at a rate set by the slowest closed-loop pole (thousands of
// iterations for h = 0.01 s). The result carries the relative residual of
// (26) so callers can check it instead of trusting the iteration.
#pragma once

#include <string>

#include <Eigen/Core>

namespace servobench::controllers {

struct DareResult {
  enum class Status { kConverged, kMaxIterations, kNumericalError };
  Status status = Status::kNumericalError;
  Eigen::MatrixXd P;  // symmetric positive (semi)definite solution
  Eigen::MatrixXd K;  // u = K x, the LQR gain
  int iterations = 0;
  double relative_residual = 0.0;  // ||rhs(26) - P||_F / ||P||_F
  std::string message;
};

// Q symmetric positive semidefinite, R symmetric positive definite,
// (A, B) stabilizable. Dimensions are checked; a mismatch is kNumericalError
// with a message.
DareResult SolveDare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                     const Eigen::MatrixXd& R, int max_iterations = 100, double tolerance = 1e-13);

// ||Q + A^T P A - (B^T P A)^T (R + B^T P B)^-1 (B^T P A) - P||_F / ||P||_F.
double DareRelativeResidual(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                            const Eigen::MatrixXd& R, const Eigen::MatrixXd& P);

}  // namespace servobench::controllers
