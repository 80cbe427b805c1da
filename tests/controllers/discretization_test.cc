#include "servobench/controllers/discretization.h"

#include <gtest/gtest.h>

namespace servobench::controllers {
namespace {

// Reference: RK4 with a 1000x finer step on x_dot = A_c x + B_c u (u held),
// a method independent of the matrix exponential.
State IntegrateRk4(const MatrixA& A_c, const MatrixB& B_c, State x, const Input& u, double h, int substeps) {
  const double dt = h / substeps;
  auto f = [&](const State& s) -> State { return A_c * s + B_c * u; };
  for (int i = 0; i < substeps; ++i) {
    const State k1 = f(x), k2 = f(x + 0.5 * dt * k1), k3 = f(x + 0.5 * dt * k2), k4 = f(x + dt * k3);
    x += dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return x;
}

// Eq. (16)-(17) as printed are not a ZOH of (11)-(12); ours must be, for any h.
TEST(Discretization, ZeroOrderHoldMatchesFineStepIntegration) {
  const ContinuousLinearModel lin = LinearizeAtHover(QuadrotorParams{});
  for (double h : {0.001, 0.01, 0.05, 0.2}) {
    const DiscreteLinearModel d = DiscretizeZoh(lin.A_c, lin.B_c, h);
    for (int trial = 0; trial < 5; ++trial) {
      const State x = State::Random();
      const Input u = Input::Random();
      const State expected = IntegrateRk4(lin.A_c, lin.B_c, x, u, h, 1000);
      EXPECT_LT((d.A * x + d.B * u - expected).norm(), 1e-11 * (1 + expected.norm())) << "h = " << h;
    }
  }
}

// The hover model's A_c is nilpotent (A_c^3 = 0), so its ZOH has a closed
// form: A = I + A_c h + A_c^2 h^2/2, B = (I h + A_c h^2/2 + A_c^2 h^3/6) B_c.
// In particular v_x <- tau_y is g h^3 / (6 M_y): the factor the paper's (17) drops.
TEST(Discretization, MatchesClosedFormForNilpotentHoverModel) {
  const QuadrotorParams params;
  const ContinuousLinearModel lin = LinearizeAtHover(params);
  const double h = 0.01;
  const DiscreteLinearModel d = DiscretizeZoh(lin.A_c, lin.B_c, h);
  const MatrixA I = MatrixA::Identity();
  const MatrixA A2 = lin.A_c * lin.A_c;
  ASSERT_LT((A2 * lin.A_c).norm(), 1e-15);
  EXPECT_LT((d.A - (I + lin.A_c * h + A2 * h * h / 2)).norm(), 1e-14);
  EXPECT_LT((d.B - (I * h + lin.A_c * h * h / 2 + A2 * h * h * h / 6) * lin.B_c).norm(), 1e-14);
  EXPECT_NEAR(d.B(0, 1), params.gravity_mps2 * h * h * h / (6 * params.inertia_kgm2[1]), 1e-15);
  EXPECT_NEAR(d.B(4, 1), h * h / (2 * params.inertia_kgm2[1]), 1e-15);
}

}  // namespace
}  // namespace servobench::controllers
