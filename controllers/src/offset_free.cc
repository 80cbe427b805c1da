#include "servobench/controllers/offset_free.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/QR>

namespace servobench::controllers {

Status OffsetFreeOptions::Validate(double control_period_s) const {
  std::ostringstream os;
  if (!(observer_time_constant_s >= 2.0 * control_period_s) || !(observer_time_constant_s <= 100.0)) {
    os << "offset_free.observer_time_constant_s: must be in [2 h = " << 2.0 * control_period_s
       << ", 100] s, got " << observer_time_constant_s;
    return Error(os.str());
  }
  if (!(max_disturbance_mps2 > 0.0) || !(max_disturbance_mps2 <= 20.0)) {
    os << "offset_free.max_disturbance_mps2: must be in (0, 20], got " << max_disturbance_mps2;
    return Error(os.str());
  }
  return {};
}

Result<std::unique_ptr<DisturbanceObserver>> DisturbanceObserver::Create(const ContinuousLinearModel& continuous,
                                                                         const DiscreteLinearModel& model,
                                                                         const OffsetFreeOptions& options) {
  auto fail = [](std::string message) { return Error(std::move(message)); };
  if (Status e = options.Validate(model.period_s); !e) return fail(e.error().message);
  std::unique_ptr<DisturbanceObserver> o(new DisturbanceObserver());
  o->options_ = options;
  o->model_ = model;
  o->h_ = model.period_s;
  // G: ZOH of the disturbance input [I_3; 0; 0] (first three columns of a B).
  MatrixB E = MatrixB::Zero();
  E.topLeftCorner<3, 3>().setIdentity();
  o->G_ = DiscretizeZoh(continuous.A_c, E, model.period_s).B.leftCols<3>();
  // The per-axis observer gains assume v_{k+1} = v_k + h d_k + (known terms).
  const double h = model.period_s;
  if (!model.A.topLeftCorner<3, 3>().isApprox(Eigen::Matrix3d::Identity(), 1e-12) ||
      !o->G_.topRows<3>().isApprox(h * Eigen::Matrix3d::Identity(), 1e-9)) {
    return fail("offset_free: the velocity block of the model is not the hover model's (A_vv = I, G_v = h I)");
  }
  const double p = std::exp(-h / options.observer_time_constant_s);
  o->l1_ = 1.0 - p * p;
  o->l2_ = (1.0 - p) * (1.0 - p) / h;
  // Target calculation: unknowns [roll, pitch, du (4)].
  Eigen::Matrix<double, kNx, 6> M;
  const MatrixA AmI = model.A - MatrixA::Identity();
  M.col(0) = AmI.col(3);
  M.col(1) = AmI.col(4);
  M.rightCols<4>() = model.B;
  const Eigen::CompleteOrthogonalDecomposition<Eigen::Matrix<double, kNx, 6>> cod(M);
  if (cod.rank() < 6) return fail("offset_free: the target calculation is singular for this model");
  o->target_pinv_ = cod.pseudoInverse();
  return o;
}

void DisturbanceObserver::Reset(const Eigen::Vector3d& v_H_mps) {
  v_ = v_H_mps;
  d_.setZero();
  initialised_ = true;
  UpdateTarget();
}

void DisturbanceObserver::Update(const State& x_prev, const Input& du_prev, const Eigen::Vector3d& v_H_mps) {
  if (!initialised_) {
    Reset(v_H_mps);
    return;
  }
  State x = x_prev;
  x.head<3>() = v_;
  const Eigen::Vector3d v_pred = (model_.A * x + model_.B * du_prev).head<3>() + h_ * d_;
  const Eigen::Vector3d innovation = v_H_mps - v_pred;
  v_ = v_pred + l1_ * innovation;
  d_ = (d_ + l2_ * innovation).cwiseMax(-options_.max_disturbance_mps2).cwiseMin(options_.max_disturbance_mps2);
  if (!v_.allFinite() || !d_.allFinite()) {  // a non-finite measurement: start over from the next one
    initialised_ = false;
    v_.setZero();
    d_.setZero();
  }
  UpdateTarget();
}

void DisturbanceObserver::RotateHeading(double delta_yaw_rad) {
  // Vectors in the old H expressed in the new one: Rz(-delta).
  const double c = std::cos(delta_yaw_rad);
  const double s = std::sin(delta_yaw_rad);
  Eigen::Matrix3d R;
  R << c, s, 0, -s, c, 0, 0, 0, 1;
  v_ = R * v_;
  d_ = R * d_;
  UpdateTarget();
}

void DisturbanceObserver::UpdateTarget() {
  const Eigen::Matrix<double, 6, 1> z = -target_pinv_ * (G_ * d_);
  delta_.setZero();
  delta_(3) = z(0);
  delta_(4) = z(1);
  u_s_ = z.tail<4>();
}

}  // namespace servobench::controllers
