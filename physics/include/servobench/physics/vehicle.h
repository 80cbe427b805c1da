// Quadrotor vehicle description: the true body and rotors the world
// simulates, the mixer geometry the controller believes, and the state types
// the world reports.
//
// Rigid body (integrated by Bullet, see world.h):
//   m v_dot_W = R_WB sum_i [0 0 f_i] - c_d v_W + m g_W        (g_W = [0 0 -g])
//   M w_dot_B = sum_i p_i x [0 0 f_i] + [0 0 sum_i sigma_i c_i f_i] - w_B x M w_B
// (c_i: rotor i's yaw moment per thrust, and 0 <= f_i <= f_max,i its limit;
// both the common value unless the rotor list gives its own, rotor_geometry.h)
// with M = diag(inertia_kgm2) set explicitly (not from the collision shape);
// the collision shape is a box of the frame's size, used only for contacts.
//
// VehicleModel is const and shareable between worlds and trials (Crocoddyl's
// model/data split); the world keeps each vehicle's mutable state apart.
//
// Limits: isotropic linear drag only; no rotor aerodynamics, no wind.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "servobench/common/result.h"
#include "servobench/physics/mixer.h"
#include "servobench/physics/rotor.h"

namespace servobench::physics {

inline constexpr double kStandardGravityMps2 = 9.81;

// Inertia and the paper: no rigid body has a principal moment larger than the
// sum of the other two (Izz = sum m (x^2 + y^2) <= Ixx + Iyy, equality for a
// flat body). Both vehicles of the paper break this: diag(0.034, 0.046, 0.098)
// (Sec. IV-A, 0.098 > 0.080) and diag(0.04, 0.04, 0.1) (Sec. IV-B). Validate()
// rejects such inertias unless allow_nonphysical_inertia is set, which a
// scenario reproducing the paper's numbers verbatim may do (Bullet integrates
// any positive diagonal). The default keeps the paper's Ixx, Iyy and takes the
// flat-body limit Izz = Ixx + Iyy = 0.080.
struct BodyParams {
  double mass_kg = 1.5;                                   // paper Sec. IV-A
  Eigen::Vector3d inertia_kgm2{0.034, 0.046, 0.080};      // diag(M), principal axes = body axes
  bool allow_nonphysical_inertia = false;                 // skip the triangle-inequality check
  Eigen::Vector3d collision_half_extents_m{0.2, 0.2, 0.05};
  double linear_drag_ns_per_m = 0.0;                      // c_d, force -c_d v_W (N per m/s)

  [[nodiscard]] Status Validate(std::string_view prefix = "body.") const;
};

struct VehicleParams {
  BodyParams body;
  RotorGeometryParams rotor_geometry;  // true geometry
  RotorParams rotor;                   // true actuator, same for all four rotors (but per-rotor limits, c_i)
  MixerParams mixer;                   // what the controller believes (defaults match the truth)

  // Also checks that the true rotors can hover: f_max,i >= h_i m g for each
  // rotor (4 * max_thrust_n >= m g on the x/+ frames).
  [[nodiscard]] Status Validate(double gravity_mps2 = kStandardGravityMps2) const;
};

// Derived, immutable quantities of one vehicle for a given physics step.
class VehicleModel {
 public:
  // Precondition: params.Validate(gravity_mps2) is ok (asserted in debug builds).
  VehicleModel(const VehicleParams& params, double physics_step_s, double gravity_mps2 = kStandardGravityMps2);

  [[nodiscard]] const VehicleParams& params() const { return params_; }
  [[nodiscard]] const Mixer& mixer() const { return mixer_; }
  [[nodiscard]] const std::array<Eigen::Vector3d, kNumRotors>& rotor_positions_B() const { return rotor_p_B_; }
  [[nodiscard]] const Eigen::Matrix4d& true_allocation() const { return true_allocation_; }
  // Each true rotor's upper limit f_max,i (N).
  [[nodiscard]] const Eigen::Vector4d& rotor_max_thrust_n() const { return rotor_max_thrust_n_; }
  // sigma_i c_i / c (RotorYawWeights): the yaw reaction is c sum_i weight_i f_i.
  [[nodiscard]] const std::array<double, kNumRotors>& yaw_weights() const { return yaw_weights_; }
  [[nodiscard]] double lag_factor() const { return lag_factor_; }             // spin-up exp(-h / T_up)
  [[nodiscard]] double down_lag_factor() const { return down_lag_factor_; }   // spin-down exp(-h / T_down)
  [[nodiscard]] double physics_step_s() const { return physics_step_s_; }
  [[nodiscard]] double gravity_mps2() const { return gravity_mps2_; }
  [[nodiscard]] double hover_thrust_n() const { return params_.body.mass_kg * gravity_mps2_; }

  // One physics step of the four rotors: thrust_n <- lag(thrust_n, true mapping(command_n)) (rotor.h).
  void StepRotors(const RotorThrusts& command_n, RotorThrusts& thrust_n) const;

 private:
  VehicleParams params_;
  double physics_step_s_;
  double gravity_mps2_;
  Mixer mixer_;
  std::array<Eigen::Vector3d, kNumRotors> rotor_p_B_;
  Eigen::Matrix4d true_allocation_;
  Eigen::Vector4d rotor_max_thrust_n_;
  std::array<double, kNumRotors> yaw_weights_;
  double lag_factor_;
  double down_lag_factor_;
};

// Where a vehicle starts. Rotor thrusts default to hover (m g / 4 each), so a
// vehicle commanded to hover does not first sag while its rotors spin up.
struct InitialState {
  Eigen::Vector3d p_W_m = Eigen::Vector3d(0, 0, 1);
  Eigen::Vector3d v_W_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_WB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
  std::optional<RotorThrusts> rotor_thrust_n;  // nullopt: hover
};

// True kinematic state of a vehicle.
struct VehicleState {
  Eigen::Vector3d p_W_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_W_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_WB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
  // [roll, pitch, yaw] (rad) of q_WB, ZYX.
  [[nodiscard]] Eigen::Vector3d EulerRpy() const;
};

// Ideal IMU: specific force f_B = R_WB^T (a_W - g_W), the acceleration
// averaged over the last physics step (contact impulses included), and the
// gyro rate. Noise is the estimator's business (estimator.h).
struct ImuSample {
  Eigen::Vector3d specific_force_B_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
};

enum class FlightStatus { kFlying, kCrashed };

struct VehicleStatus {
  FlightStatus status = FlightStatus::kFlying;
  double crash_time_s = 0.0;  // valid when crashed
  std::string cause;          // e.g. "ground contact", "collision with vehicle 2"
};

}  // namespace servobench::physics
