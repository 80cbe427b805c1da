// Internal to mpc_qp_setup.cc and mpc_qp_solve.cc: the row layout of the QP
// and the updates of the active-set factorization, shared by the setup
// (which factors the initial working set once) and the solve.
#pragma once

#include <Eigen/Core>
#include <Eigen/Jacobi>

namespace servobench::controllers::internal {

constexpr int kInputRows = 8;  // per stage k = 0..N-1
constexpr int kStateRows = 6;  // per stage k = 1..N

// Givens rotations are Eigen's: makeGivens(p, q, &r) gives G with
// G^T [p; q] = [r; 0], and J <- J G rotates J^T n (= d) the same way, so
// J^T N_active = [R; 0] is kept while J J^T = H^-1 is unchanged.

// Appends the row with d = J^T n (n the row's normal) to the factorization
// J^T N_active = [R; 0] of size q, rotating columns q..end of J.
inline void AddToFactor(Eigen::MatrixXd& J, Eigen::MatrixXd& R, Eigen::VectorXd& d, int q) {
  const Eigen::Index n = J.cols();
  Eigen::JacobiRotation<double> G;
  for (Eigen::Index i = n - 1; i > q; --i) {
    if (d[i] == 0.0) continue;
    G.makeGivens(d[i - 1], d[i], &d[i - 1]);
    d[i] = 0.0;
    J.applyOnTheRight(i - 1, i, G);
  }
  R.col(q).head(q + 1) = d.head(q + 1);
}

// Removes working-set position l of q, restoring R to triangular form.
inline void DropFromFactor(Eigen::MatrixXd& J, Eigen::MatrixXd& R, int l, int q) {
  for (int j = l; j < q - 1; ++j) R.col(j).head(j + 2) = R.col(j + 1).head(j + 2);
  R.col(q - 1).head(q).setZero();
  Eigen::JacobiRotation<double> G;
  for (int j = l; j < q - 1; ++j) {
    G.makeGivens(R(j, j), R(j + 1, j), &R(j, j));
    R(j + 1, j) = 0.0;
    R.block(j, j + 1, 2, q - 2 - j).applyOnTheLeft(0, 1, G.adjoint());
    J.applyOnTheRight(j, j + 1, G);
  }
}

}  // namespace servobench::controllers::internal
