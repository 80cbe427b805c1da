// A Bullet (float64) world of quadrotors over a ground plane, stepped one
// control period at a time in fixed physics substeps.
//
// Per substep h (default 1 ms), for every flying vehicle: the rotors advance
// (rotor.h: true mapping, clamp, exact first-order lag), each rotor's thrust
// R_WB [0 0 f_i] is applied at its position R_WB p_i (so roll/pitch torque
// comes from geometry), plus the yaw reaction torque R_WB [0 0 sum sigma_i c f_i]
// and the drag -c_d v_W; then Bullet integrates (semi-implicit Euler,
// implicit gyroscopic term w x M w, diagonal inertia set from the parameters).
// Integration error: free fall z_k = z_0 - g h^2 k (k + 1) / 2, i.e. position
// off the analytic curve by g h t / 2 (4.9 mm after 1 s at 1 kHz), velocity exact.
//
// Contacts: any contact (penetration distance <= 0) of a vehicle with the
// ground or another vehicle crashes it: status kCrashed with time and cause,
// its body leaves the simulation and its state is frozen (zero velocity) at
// the crash pose; the other vehicles go on. There is no landing.
//
// Cells: the vehicles live in several Bullet worlds ("cells", each with its
// own ground plane), at most 16 vehicles each when added, in the order they
// are added. Before every control period, two vehicles of different cells
// whose bounding spheres, grown by how far each can move in one period
// (|v| T + a_max T^2 / 2, a_max from full thrust, gravity and drag), come
// within 0.25 m have their cells merged into one Bullet world; merged cells
// stay merged. So vehicles that can touch always share a world, and a
// collision is found and reported as in a single world. Cells are stepped
// independently, concurrently when Step is given a ParallelFor.
//
// Determinism: each World owns fresh Bullet worlds (broadphase, dispatcher,
// solver and their caches), so the same inputs give bit-identical states,
// whatever other worlds exist in the process and whatever the ParallelFor
// (the cells do not depend on it, and each cell is stepped by one thread).
// A body with no contact point evolves in Bullet independently of the other
// bodies of its world, so the split gives the states of one big world bit
// for bit; it can differ only while a body holds contact points (within
// Bullet's 4 cm margin of the ground or another body, i.e. in the substeps
// before a crash). The world draws no random numbers; noise lives in
// StateEstimator and CameraSensor, each seeded.
//
// The world knows bodies, rotors and targets only; the state estimator
// (estimator.h) and camera sensor (camera.h) are separate per-vehicle
// objects fed with state(id) / imu(id) after each Step().
//
// Limits: vehicles added after the first Step start at that time; no wind;
// commands are held constant over a control period (zero-order hold).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/physics/mixer.h"
#include "servobench/physics/target.h"
#include "servobench/physics/vehicle.h"

namespace servobench::physics {

struct WorldParams {
  double physics_step_s = 0.001;   // 1 kHz
  double control_period_s = 0.01;  // 100 Hz, must be a whole number of physics steps
  double gravity_mps2 = kStandardGravityMps2;
  bool ground_enabled = true;
  double ground_height_m = 0.0;

  [[nodiscard]] Status Validate() const;
  [[nodiscard]] int SubstepsPerControlPeriod() const;
};

using VehicleId = int;

// Runs task(i) for every i in [0, count), in any order and possibly
// concurrently; returns when all are done.
using ParallelFor = std::function<void(int count, const std::function<void(int)>& task)>;
using TargetId = int;

class World {
 public:
  // Precondition: params.Validate() is ok (asserted in debug builds).
  explicit World(const WorldParams& params);
  ~World();
  World(World&&) noexcept;
  World& operator=(World&&) noexcept;
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  // Precondition: the model is not null and was built with this world's
  // physics_step_s and gravity (asserted in debug builds). Ids are 0, 1, 2, ...
  VehicleId AddVehicle(std::shared_ptr<const VehicleModel> model, const InitialState& initial);
  // Convenience: builds the model. Precondition: params.Validate(gravity) is ok.
  VehicleId AddVehicle(const VehicleParams& params, const InitialState& initial);
  // Precondition: target.Validate() is ok (asserted in debug builds).
  TargetId AddTarget(const Target& target);

  // Rotor thrust commands (N), held until changed; go through the true mapping.
  void SetRotorCommands(VehicleId id, const RotorThrusts& commands_n);
  // Mixes [tau_x, tau_y, tau_z, nu_z] with the believed geometry and thrust
  // mapping (mixer.h) and sets the resulting rotor commands (MixResult::commands_n).
  MixResult SetWrenchCommand(VehicleId id, const Wrench& command);

  // Advances one control period (SubstepsPerControlPeriod() physics steps).
  void Step();
  // The same, with the cells stepped through parallel_for (the states are
  // bit-identical to Step()'s).
  void Step(const ParallelFor& parallel_for);
  // Step() in parts, for a caller that schedules them on its own workers:
  // PrepareStep() (merges the cells that may touch within the period, from
  // the states after the last step; it reads and writes no command, so it
  // may run while other threads call SetWrenchCommand/SetRotorCommands for
  // any vehicles), then StepCell(c) once for every c in [0, num_cells()),
  // in any order and concurrently, then FinishStep() (the tick advances).
  // Step() is exactly these three.
  void PrepareStep();
  void StepCell(int cell);
  void FinishStep();

  [[nodiscard]] const VehicleState& state(VehicleId id) const;
  [[nodiscard]] const ImuSample& imu(VehicleId id) const;
  [[nodiscard]] const VehicleStatus& status(VehicleId id) const;
  [[nodiscard]] const RotorThrusts& rotor_thrusts_n(VehicleId id) const;   // true, after the lag
  [[nodiscard]] const RotorThrusts& rotor_commands_n(VehicleId id) const;
  [[nodiscard]] const VehicleModel& model(VehicleId id) const;
  [[nodiscard]] const Target& target(TargetId id) const;
  [[nodiscard]] const std::vector<Eigen::Vector3d>& target_points_W(TargetId id) const;

  [[nodiscard]] int num_vehicles() const;
  [[nodiscard]] int num_targets() const;
  [[nodiscard]] int num_cells() const;      // Bullet worlds the vehicles live in (see Cells above)
  // The cell vehicle id lives in, and how many vehicles a cell holds
  // (crashed ones included): fixed from one PrepareStep to the next, so a
  // caller may start StepCell(c) as soon as the commands of the cell's
  // vehicles are set, while other cells' vehicles are still being commanded.
  [[nodiscard]] int cell_of(VehicleId id) const;
  [[nodiscard]] int cell_size(int cell) const;
  [[nodiscard]] std::int64_t tick() const;  // control periods done
  [[nodiscard]] double time_s() const;      // tick() * control_period_s
  [[nodiscard]] const WorldParams& params() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace servobench::physics
