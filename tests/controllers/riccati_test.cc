#include "servobench/controllers/riccati.h"

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "servobench/controllers/discretization.h"

namespace servobench::controllers {
namespace {

// Q_f of Eq. (26) is the terminal weight of every MPC solve; a wrong Q_f
// silently changes the controller. Check the residual and compare with the
// plain fixed-point iteration of (26), an independent (slow) method.
TEST(Riccati, SolvesPaperDareAndAgreesWithFixedPointIteration) {
  const ContinuousLinearModel lin = LinearizeAtHover(QuadrotorParams{});
  const DiscreteLinearModel d = DiscretizeZoh(lin.A_c, lin.B_c, 0.01);
  Eigen::MatrixXd Q = Eigen::VectorXd((Eigen::VectorXd(9) << 100, 100, 100, 1, 1, 1, 1, 1, 1).finished()).asDiagonal();
  Eigen::MatrixXd R = Eigen::Vector4d(2, 2, 2, 1).asDiagonal();
  const DareResult res = SolveDare(d.A, d.B, Q, R);
  ASSERT_EQ(res.status, DareResult::Status::kConverged) << res.message;
  EXPECT_LT(res.relative_residual, 1e-12);
  EXPECT_LT(res.iterations, 40);

  Eigen::MatrixXd P = Q;
  const Eigen::MatrixXd A = d.A, B = d.B;
  for (int it = 0; it < 200000; ++it) {
    const Eigen::MatrixXd BtPA = B.transpose() * P * A;
    const Eigen::MatrixXd next =
        Q + A.transpose() * P * A - BtPA.transpose() * (R + B.transpose() * P * B).ldlt().solve(BtPA);
    if ((next - P).norm() < 1e-13 * next.norm()) {
      P = next;
      break;
    }
    P = next;
  }
  EXPECT_LT((P - res.P).norm() / P.norm(), 1e-8);
  // The LQR gain stabilizes the discrete model.
  const Eigen::MatrixXd closed = A + B * res.K;
  EXPECT_LT(closed.eigenvalues().cwiseAbs().maxCoeff(), 1.0);
}

// Scalar DARE has the closed form p = (q + (a^2 - 1) r/b^2 ... ): check
// p = a^2 p - a^2 b^2 p^2 / (r + b^2 p) + q through the quadratic's root.
TEST(Riccati, ScalarDareMatchesQuadraticFormula) {
  const double a = 1.2, b = 0.5, q = 2.0, r = 3.0;
  // b^2 p^2 + (r - a^2 r - q b^2) p - q r = 0
  const double A2 = b * b, B1 = r - a * a * r - q * b * b, C0 = -q * r;
  const double p = (-B1 + std::sqrt(B1 * B1 - 4 * A2 * C0)) / (2 * A2);
  const DareResult res = SolveDare(Eigen::MatrixXd::Constant(1, 1, a), Eigen::MatrixXd::Constant(1, 1, b),
                                   Eigen::MatrixXd::Constant(1, 1, q), Eigen::MatrixXd::Constant(1, 1, r));
  ASSERT_EQ(res.status, DareResult::Status::kConverged);
  EXPECT_NEAR(res.P(0, 0), p, 1e-10 * p);
}

TEST(Riccati, RejectsIndefiniteInputWeight) {
  const DareResult res = SolveDare(Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Identity(2, 1),
                                   Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Constant(1, 1, -1.0));
  EXPECT_EQ(res.status, DareResult::Status::kNumericalError);
  EXPECT_NE(res.message.find("R is not positive definite"), std::string::npos);
}

}  // namespace
}  // namespace servobench::controllers
