// Image-based visual servoing, the paper's Sec. II-A, Eq. (1)-(4).
//
//   s~ = s - s*                                             (1)
//   s~_dot = L_s v_c                                        (2)
//   L_s,i = [ -1/Z   0   x/Z   x y   -(1 + x^2)   y ]
//           [  0   -1/Z  y/Z  1 + y^2   -x y     -x ]      (3), one point
//   v_c = -eta L_s^+ s~                                     (4)
//
// s holds the normalised image coordinates (x, y) = (X/Z, Y/Z) of k >= 4
// points in the camera frame C (OpenCV: x right, y down, z optical axis),
// stacked [x_0, y_0, x_1, y_1, ...]; v_c = [v; omega] is the camera's
// twist in C (m/s, rad/s). L_s^+ is the Moore-Penrose pseudo-inverse. It is
// computed without forming L^T L (which would square the condition number):
// the 2k x 6 rows are folded one by one into a 6x6 triangular factor R by
// Givens rotations (L = Q [R; 0], so L^+ s~ = R^+ (Q^T s~)). When a cheap
// bound (||R||_F ||R^-1||_F) proves sigma_min / sigma_max above
// kIbvsRankTolerance, R^+ = R^-1 (triangular solve); otherwise R^+ comes from
// a fixed-size 6x6 Jacobi SVD with singular values below
// kIbvsRankTolerance * sigma_max treated as zero (ViSP's default 1e-6).
// Everything is fixed-size: no heap, whatever the number of points.
// Departure from the paper: when L_s has rank < 6 (degenerate feature
// configuration) the law reports ok = false and commands nothing, rather
// than applying a pseudo-inverse that leaves some DoF uncontrolled; the
// caller treats it like feature loss.
//
// Depth in L_s (the classic choices of the visual-servoing literature):
//   kCurrent: the measured Z of each point (what the sensor reports now);
//   kDesired: Z* of each point at the goal pose (L_s* is then constant, and
//             for a kinematic camera the error decays as (1 - eta h)^k to first order);
//   kMean:    L = (L_s(s, Z) + L_s(s*, Z*)) / 2, the "mean of both" of
//             Malis (2004) / Chaumette & Hutchinson (2006) (not the mean depth).
// Note that kDesired and kMean also evaluate x, y in L at s* (kDesired) or
// at both (kMean), as in those references.
//
// Adaptive gain (ViSP's vpAdaptiveGain): with e = ||s~||_inf,
//   eta(e) = (eta_0 - eta_inf) exp(-eta_slope_0 e / (eta_0 - eta_inf)) + eta_inf,
// i.e. eta_0 at zero error (fast final convergence), eta_inf for large
// errors (gentle start), eta'(0) = -eta_slope_0.
//
// Errors: a point counts only if valid, finite, with measured depth > 0 (not
// needed in kDesired) and goal depth > 0 (not needed in kCurrent); s~ and its
// norms are taken over the usable points only.
//
// Limits: point features only; no visibility or joint-limit tasks.
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "servobench/common/result.h"

namespace servobench::controllers {

using Twist = Eigen::Matrix<double, 6, 1>;  // [v (m/s); omega (rad/s)]

enum class DepthMode { kCurrent, kDesired, kMean };
std::string_view ToString(DepthMode mode);
std::optional<DepthMode> ParseDepthMode(std::string_view name);  // "current", "desired", "mean"

struct IbvsOptions {
  double gain = 0.5;                 // eta (1/s), constant gain; the paper's experiments
  bool adaptive_gain = false;        // use eta(e) above instead of `gain`
  double gain_at_zero = 1.0;         // eta_0 (1/s), adaptive only
  double gain_at_infinity = 0.3;     // eta_inf (1/s), adaptive only, < eta_0
  double gain_slope_at_zero = 30.0;  // eta_slope_0 (1/s per unit of normalised error), adaptive only
  DepthMode depth = DepthMode::kCurrent;
  int min_features = 4;              // fewer usable points: no control (feature loss)
  int max_features = 16;             // capacity of the preallocated workspace

  // ok when valid, else the Error "ibvs.field: reason, got value".
  [[nodiscard]] Status Validate() const;
};

// Interaction matrix (3) of one point at normalised (x, y) and depth Z > 0.
[[nodiscard]] Eigen::Matrix<double, 2, 6> InteractionMatrix(double x, double y, double depth_m);

struct IbvsResult {
  bool ok = false;             // false: fewer than min_features usable points, or rank < 6
  Twist v_c = Twist::Zero();   // (4), camera frame; zero when !ok
  double gain = 0.0;           // eta actually used
  int num_features = 0;        // usable points
  int rank = 0;                // numerical rank of L_s
  double error_norm = 0.0;     // ||s~||_2 over usable points (normalised units)
  std::string_view message;    // static text when !ok
};

// One point as the controller sees it: normalised coordinates and depth,
// and whether the sensor delivered it this frame.
struct FeatureMeasurement {
  Eigen::Vector2d s = Eigen::Vector2d::Zero();
  double depth_m = 0.0;
  bool valid = false;
};

// The goal of one point: s* and its depth Z* at the goal pose.
struct FeatureGoal {
  Eigen::Vector2d s = Eigen::Vector2d::Zero();
  double depth_m = 1.0;
};

// Stateless law with a preallocated workspace: Compute() allocates nothing
// for up to options.max_features points. One instance per vehicle.
// Singular values of L_s below this fraction of the largest count as zero.
inline constexpr double kIbvsRankTolerance = 1e-6;

// Least squares in 6 unknowns, row by row, without heap: min ||L x - e||
// with minimum ||x|| (x = L^+ e, Moore-Penrose), for any number of rows.
// AddRow() applies Givens rotations that keep R upper triangular with
// R^T R = L^T L and R^T z = L^T e; Solve() back-substitutes when R is
// provably well conditioned, else takes the SVD of the fixed 6x6 R.
class LeastSquares6 {
 public:
  void Reset();
  void AddRow(const Eigen::Matrix<double, 1, 6>& a, double b);
  // x = L^+ e with singular values <= relative_tolerance * sigma_max dropped;
  // returns the numerical rank (0 for no rows or L = 0, then x = 0).
  int Solve(double relative_tolerance, Twist* x) const;

 private:
  Eigen::Matrix<double, 6, 6> R_ = Eigen::Matrix<double, 6, 6>::Zero();
  Twist z_ = Twist::Zero();  // first 6 entries of Q^T e
};

class IbvsLaw {
 public:
  // Fails with the message of options.Validate() when it does not pass.
  static Result<std::unique_ptr<IbvsLaw>> Create(const IbvsOptions& options);

  // Precondition: measured.size() == goal.size() <= max_features (asserted in debug builds;
  // per-tick code does not throw).
  // Points with !valid (or non-finite values, or depth <= 0) are skipped.
  // The returned reference stays valid until the next call.
  const IbvsResult& Compute(std::span<const FeatureMeasurement> measured, std::span<const FeatureGoal> goal);

  [[nodiscard]] const IbvsOptions& options() const { return options_; }
  // Gain for an error e = ||s~||_inf (constant or adaptive).
  [[nodiscard]] double GainFor(double error_inf) const;

 private:
  explicit IbvsLaw(const IbvsOptions& options) : options_(options) {}

  IbvsOptions options_;
  IbvsResult result_;
  LeastSquares6 least_squares_;  // fixed-size workspace: no heap in Compute()
};

}  // namespace servobench::controllers
