// Internal to estimation/: the state of one identification (Identify(),
// identification.h) shared by its three parts: the model's residuals and the
// Ceres problem (identification_model.cc), the rows and windows taken from the
// log and the priors (identification_log.cc), and the identifiability tests
// and the report (identification.cc).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <ceres/evaluation_callback.h>
#include <ceres/problem.h>

#include "servobench/common/result.h"
#include "servobench/estimation/identification.h"

namespace servobench::estimation::internal {

constexpr int kP = kNumParameters;
constexpr double kGravity = 9.81;
constexpr double kMinTimeConstant = 1e-4;

inline int Idx(ParameterId id) { return static_cast<int>(id); }

// Basis of the rotor target g = sum_b theta_b phi_b(u): b = 0 -> u (scale),
// 1 -> 1 (offset), 2 -> u^2 (quad).
constexpr int kBases = 3;

// Everything the residuals read, precomputed from the log; the T-dependent
// part is refreshed by the evaluation callback.
struct Data {
  double mass_kg = 0.0;
  std::vector<double> t;                      // row times
  std::array<std::vector<double>, 4> u;       // per rotor command
  std::array<Eigen::Vector3d, 4> p_B;         // rotor positions
  std::array<double, 4> sigma{};              // yaw weights sigma_i c_i / c (spin signs when c_i = c)
  bool quadratic = false;
  double u_center = 0.0;                      // throttle logs: the basis is centred here
  bool use_drag = false;
  std::vector<TimeInterval> intervals;        // the fitted parts of the log

  // Translational rows.
  struct Row {
    int k = 0;
    Eigen::Vector3d f_meas = Eigen::Vector3d::Zero();
    Eigen::Vector3d drag_regressor = Eigen::Vector3d::Zero();  // R^T v (0 if unknown)
  };
  std::vector<Row> rows_train, rows_valid;

  // Rotational windows [a, b].
  struct Window {
    int a = 0, b = 0;
    Eigen::Vector3d w_dot = Eigen::Vector3d::Zero();  // (w_b - w_a) / (t_b - t_a)
    Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   // window means of w_y w_z, w_z w_x, w_x w_y
    int index = 0;                                    // into the cache
  };
  std::vector<Window> win_train, win_valid;

  // Cache at time constant cache_T.
  double cache_T = -1.0;
  // S[b][k] = sum_i lagged phi_b(u_i)(k) and d/dT.
  std::array<std::vector<double>, kBases> S, dS;
  // G[b][axis][window] = window mean of sum_i a_axis,i z_ib (axis 2: sigma_i instead of c sigma_i).
  std::array<std::array<std::vector<double>, 3>, kBases> G, dG;
  std::vector<Window> all_windows;  // train then valid, `index` refers to it
};

// Refreshes the T-dependent part of `d` (the lagged bases and their
// derivative in T) unless it is already at T.
void RefreshCache(Data& d, double T);

class Cache : public ceres::EvaluationCallback {
 public:
  Cache(Data* data, const double* T) : data_(data), T_(T) {}
  void PrepareForEvaluation(bool, bool) override { RefreshCache(*data_, *T_); }

 private:
  Data* data_;
  const double* T_;
};

// The state of one identification: the log's data, the parameter vectors and
// the Ceres problem of the latest solve (the cache points into `d` and
// `value`, so a Fit stays where it was made).
struct Fit {
  const IdentificationOptions& options;
  IdentificationResult& result;
  Data d;
  std::array<double, kP> prior{}, scale{};
  std::array<bool, kP> candidate{};
  std::array<std::string, kP> notes;
  std::array<bool, kP> positive{};  // must stay positive, with a lower bound
  std::array<double, kP> lower{};
  std::array<double, kP> value{};
  std::array<bool, kP> free{};
  Eigen::Vector3d inv_sigma_f = Eigen::Vector3d::Ones(), inv_sigma_w = Eigen::Vector3d::Ones();
  std::vector<ceres::ResidualBlockId> blocks;
  std::unique_ptr<ceres::Problem> problem;
  std::unique_ptr<Cache> cache;

  Fit(const IdentificationOptions& o, IdentificationResult& r) : options(o), result(r) {}
  Fit(const Fit&) = delete;
  Fit& operator=(const Fit&) = delete;

  [[nodiscard]] double T() const { return value[Idx(ParameterId::kTimeConstant)]; }
};

// Residuals in physical units (unit weights) over a set of rows / windows.
struct Residuals {
  std::vector<Eigen::Vector3d> f, f_meas;   // per row
  std::vector<Eigen::Vector3d> w, w_meas;   // per window
};

// The unit-weight residuals of `rows` and `wins` at the parameters `v`.
Residuals Evaluate(const Data& d, const std::vector<Data::Row>& rows, const std::vector<Data::Window>& wins,
                   const std::array<double, kP>& v);

// RMS and R^2 of `res` against `meas` over the components in `use`.
void Quality(const std::vector<Eigen::Vector3d>& res, const std::vector<Eigen::Vector3d>& meas,
             const std::array<bool, 3>& use, double& rms, double& r2);

// Rebuilds the problem and solves it with the parameters of `free_now` free;
// whether Ceres converged.
bool Solve(Fit& fit, bool robust, const std::array<bool, kP>& free_now);

// Stage 1: the noise levels of the six channels and the weights from them.
void EstimateNoiseLevels(Fit& fit);

// Fills fit.d from the log (actuator, segments, rows, windows) and sets the
// priors and the candidate parameters.
Status Prepare(const FlightLog& log, Fit& fit);

// `v` as an ostream prints it, for messages.
std::string Num(double v);

}  // namespace servobench::estimation::internal
