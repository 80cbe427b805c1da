#include "servobench/controllers/discretization.h"

#include <unsupported/Eigen/MatrixFunctions>

namespace servobench::controllers {

DiscreteLinearModel DiscretizeZoh(const MatrixA& A_c, const MatrixB& B_c, double period_s) {
  constexpr int n = kNx + kNu;
  Eigen::Matrix<double, n, n> augmented = Eigen::Matrix<double, n, n>::Zero();
  augmented.topLeftCorner<kNx, kNx>() = A_c * period_s;
  augmented.topRightCorner<kNx, kNu>() = B_c * period_s;
  const Eigen::Matrix<double, n, n> expm = augmented.exp();
  DiscreteLinearModel model;
  model.A = expm.topLeftCorner<kNx, kNx>();
  model.B = expm.topRightCorner<kNx, kNu>();
  model.period_s = period_s;
  return model;
}

}  // namespace servobench::controllers
