// ibvs_pd: the textbook IBVS quadrotor controller, as one pure function.
//
//   features -> IBVS camera twist v_c -> world velocity reference v_ref
//            -> P velocity loop: desired specific force f -> thrust, roll*, pitch*
//            -> PD attitude loop -> torques;  output [tau_x, tau_y, tau_z, thrust]
//
// No MPC, no integral action, no state. Header-only, plain C++ doubles, no
// dependency but <cmath>: the servobench plugin (ibvs_pd_plugin.cc) wraps
// it, and the same law written anywhere else (a remote client in another
// language) gives bit-identical commands when it performs the operations
// below in the same order. Each step lists its operations exactly; "a + b
// + c" means (a + b) + c, every product and sum rounds to a double, and no
// operation is fused (C/C++: compile with -ffp-contract=off; Python floats
// never fuse). sqrt, sin, cos, atan2 are the C library's (Python's math
// calls the same ones); remainder is IEEE 754's (exact everywhere).
//
// Frames and units are servobench's (servobench/controllers/controller.h):
// W world (z up), B body (x forward, y left, z up), C camera (OpenCV: x
// right, y down, z along the optical axis); SI units, angles in radians.
//
// 1. Points. Point i is used when valid, x, y, x*, y*, Z are finite and
//    Z > 0 (Z: the point's current depth). Fewer than kMinPoints used
//    points: v_c = 0 (the vehicle holds its position: v_ref = 0 below).
//
// 2. IBVS, v_c = -gain (L^T L)^-1 L^T (s - s*), on the normal equations.
//    A (6x6) and b (6) start at 0.0. For each used point in index order:
//      iz = 1.0 / Z;  ex = x - x*;  ey = y - y*
//      r0 = [-iz, 0.0, x * iz, x * y, -(1.0 + x * x), y]
//      r1 = [0.0, -iz, y * iz, 1.0 + y * y, -(x * y), -x]
//      for (r, e) in ((r0, ex), (r1, ey)):
//        for j in 0..5: for k in 0..5: A[j][k] = A[j][k] + r[j] * r[k]
//        for j in 0..5: b[j] = b[j] + r[j] * e
//    Then Gaussian elimination with partial pivoting on M = [A | b] (6x7):
//      scale = max |A[j][k]|;  if scale == 0: singular
//      for c in 0..5:
//        p = c; for r in c+1..5: if |M[r][c]| > |M[p][c]|: p = r   (first largest)
//        if |M[p][c]| <= kPivotTolerance * scale: singular
//        swap rows p and c
//        for r in c+1..5: f = M[r][c] / M[c][c];  for k in c..6: M[r][k] = M[r][k] - f * M[c][k]
//      for r in 5..0: t = M[r][6]; for k in r+1..5: t = t - M[r][k] * u[k];  u[r] = t / M[r][r]
//      v_c[j] = -gain * u[j]        (i.e. (-gain) * u[j])
//    Singular: v_c = 0, as for too few points.
//
// 3. Velocity reference, world frame (only the linear part v_c[0..2] is used):
//      R_WB from q_WB = (w, x, y, z) (a unit quaternion, not renormalised):
//        R[0] = [1.0 - 2.0 * (y*y + z*z), 2.0 * (x*y - w*z),       2.0 * (x*z + w*y)]
//        R[1] = [2.0 * (x*y + w*z),       1.0 - 2.0 * (x*x + z*z), 2.0 * (y*z - w*x)]
//        R[2] = [2.0 * (x*z - w*y),       2.0 * (y*z + w*x),       1.0 - 2.0 * (x*x + y*y)]
//      a matrix times a vector: out[i] = m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2]
//      v_B = R_BC v_c[0..2];  v_ref = R_WB v_B
//      n = sqrt(v_ref[0] * v_ref[0] + v_ref[1] * v_ref[1] + v_ref[2] * v_ref[2])
//      if n > max_speed: k = max_speed / n; v_ref[i] = v_ref[i] * k
//
// 4. P velocity loop and thrust:
//      a[i] = kv * (v_ref[i] - v_W[i]);  f = [a[0], a[1], a[2] + g]
//      thrust = m * (f[0] * R[0][2] + f[1] * R[1][2] + f[2] * R[2][2])
//      clamped to [0.0, 2.0 * m * g]      ((2.0 * m) * g; below: the low end, above: the high end)
//
// 5. Attitude reference, in the heading frame of the current yaw psi = rpy[2]:
//      cp = cos(psi); sp = sin(psi)
//      fx = cp * f[0] + sp * f[1];  fy = -sp * f[0] + cp * f[1]      ((-sp) * f[0])
//      pitch* = atan2(fx, f[2]);  roll* = atan2(-fy, sqrt(fx * fx + f[2] * f[2]))
//      each clamped to [-max_tilt, max_tilt];  yaw* = goal_yaw
//    (small angles: pitch* = a_x / g accelerates +x, roll* = -a_y / g accelerates +y.)
//
// 6. PD attitude loop, per axis i (0 roll, 1 pitch, 2 yaw):
//      e = remainder(att*[i] - rpy[i], kTwoPi)           (wrapped to [-pi, pi])
//      tau[i] = J[i] * (kp_att[i] * e - kd_att[i] * omega_B[i])
//
// Output: [tau[0], tau[1], tau[2], thrust] (N m, N), servobench's `wrench`
// command level. The believed mass m, inertia diagonal J and gravity g come
// from the controller's setup; the gains from its params. A non-finite state
// gives a non-finite command (servobench rejects it: controller_error).
#pragma once

#include <cmath>

namespace ibvs_pd {

inline constexpr int kMinPoints = 4;
inline constexpr double kPivotTolerance = 1e-12;
inline constexpr double kTwoPi = 6.283185307179586;  // 2 pi rounded to a double (Python: math.tau)
inline constexpr double kDegToRad = 0.017453292519943295;  // pi / 180 rounded to a double

// The params of the servobench type `ibvs_pd` (defaults in brackets).
struct Gains {
  double gain = 0.5;                        // IBVS gain eta (1/s)
  double kv = 2.0;                          // velocity loop (1/s)
  double kp_att[3] = {100.0, 100.0, 16.0};  // attitude P (1/s^2): roll, pitch, yaw
  double kd_att[3] = {16.0, 16.0, 8.0};     // attitude D (1/s)
  double max_tilt_rad = 20.0 * kDegToRad;   // |roll*|, |pitch*|; params give max_tilt_deg * kDegToRad
  double max_speed_mps = 1.0;               // norm of v_ref
};

// What the controller believes about the vehicle.
struct Vehicle {
  double mass_kg = 1.5;
  double inertia_kgm2[3] = {0.034, 0.046, 0.098};  // diagonal of J, body frame
  double gravity_mps2 = 9.81;
  double R_BC[3][3] = {{1.0, 0.0, 0.0}, {0.0, 1.0, 0.0}, {0.0, 0.0, 1.0}};  // camera axes in body coordinates, [row][column]
};

// One target point: its current normalised image coordinates and depth, and its goal.
struct Point {
  double x = 0.0, y = 0.0;            // normalised (X/Z, Y/Z), camera frame
  double depth_m = 0.0;               // Z, current
  double x_goal = 0.0, y_goal = 0.0;  // s*
  bool valid = false;                 // detected in the last frame
};

// The state estimate.
struct State {
  double v_W_mps[3] = {0.0, 0.0, 0.0};
  double q_WB[4] = {1.0, 0.0, 0.0, 0.0};  // w, x, y, z
  double rpy_rad[3] = {0.0, 0.0, 0.0};    // ZYX Euler angles of q_WB
  double omega_B_radps[3] = {0.0, 0.0, 0.0};
  double goal_yaw_rad = 0.0;              // the current segment's goal yaw
};

struct Output {
  double wrench[4] = {0.0, 0.0, 0.0, 0.0};  // tau_x, tau_y, tau_z (N m, body), thrust (N)
  double v_c[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};  // step 2 (zero when not servoing)
  double v_ref_W_mps[3] = {0.0, 0.0, 0.0};  // step 3
  int num_used = 0;                         // step 1
  bool servoing = false;                    // v_c came from the features (enough points, not singular)
};

inline bool Usable(const Point& p) {
  return p.valid && std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.x_goal) &&
         std::isfinite(p.y_goal) && std::isfinite(p.depth_m) && p.depth_m > 0.0;
}

// Step 2 from the used points: false (v_c untouched) when singular.
inline bool SolveIbvs(const Point* points, int count, double gain, double v_c[6]) {
  double M[6][7] = {};
  for (int i = 0; i < count; ++i) {
    const Point& p = points[i];
    if (!Usable(p)) continue;
    const double iz = 1.0 / p.depth_m;
    const double ex = p.x - p.x_goal;
    const double ey = p.y - p.y_goal;
    const double r0[6] = {-iz, 0.0, p.x * iz, p.x * p.y, -(1.0 + p.x * p.x), p.y};
    const double r1[6] = {0.0, -iz, p.y * iz, 1.0 + p.y * p.y, -(p.x * p.y), -p.x};
    const double* rows[2] = {r0, r1};
    const double errors[2] = {ex, ey};
    for (int row = 0; row < 2; ++row) {
      const double* r = rows[row];
      for (int j = 0; j < 6; ++j)
        for (int k = 0; k < 6; ++k) M[j][k] = M[j][k] + r[j] * r[k];
      for (int j = 0; j < 6; ++j) M[j][6] = M[j][6] + r[j] * errors[row];
    }
  }
  double scale = 0.0;
  for (int j = 0; j < 6; ++j)
    for (int k = 0; k < 6; ++k) scale = std::fabs(M[j][k]) > scale ? std::fabs(M[j][k]) : scale;
  if (!(scale > 0.0)) return false;
  for (int c = 0; c < 6; ++c) {
    int p = c;
    for (int r = c + 1; r < 6; ++r)
      if (std::fabs(M[r][c]) > std::fabs(M[p][c])) p = r;
    if (!(std::fabs(M[p][c]) > kPivotTolerance * scale)) return false;
    if (p != c) {
      for (int k = 0; k < 7; ++k) {
        const double t = M[c][k];
        M[c][k] = M[p][k];
        M[p][k] = t;
      }
    }
    for (int r = c + 1; r < 6; ++r) {
      const double f = M[r][c] / M[c][c];
      for (int k = c; k < 7; ++k) M[r][k] = M[r][k] - f * M[c][k];
    }
  }
  double u[6] = {};
  for (int r = 5; r >= 0; --r) {
    double t = M[r][6];
    for (int k = r + 1; k < 6; ++k) t = t - M[r][k] * u[k];
    u[r] = t / M[r][r];
  }
  for (int j = 0; j < 6; ++j) v_c[j] = -gain * u[j];
  return true;
}

// R_WB of a unit quaternion (w, x, y, z), step 3.
inline void RotationFromQuaternion(const double q[4], double R[3][3]) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  R[0][0] = 1.0 - 2.0 * (y * y + z * z);
  R[0][1] = 2.0 * (x * y - w * z);
  R[0][2] = 2.0 * (x * z + w * y);
  R[1][0] = 2.0 * (x * y + w * z);
  R[1][1] = 1.0 - 2.0 * (x * x + z * z);
  R[1][2] = 2.0 * (y * z - w * x);
  R[2][0] = 2.0 * (x * z - w * y);
  R[2][1] = 2.0 * (y * z + w * x);
  R[2][2] = 1.0 - 2.0 * (x * x + y * y);
}

inline void Rotate(const double m[3][3], const double v[3], double out[3]) {
  for (int i = 0; i < 3; ++i) out[i] = m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2];
}

inline double Clamp(double v, double lo, double hi) {
  if (v < lo) return lo;
  if (v > hi) return hi;
  return v;
}

// One control tick: steps 1-6.
inline void Step(const Gains& gains, const Vehicle& vehicle, const Point* points, int count, const State& state,
                 Output& out) {
  // 1-2. Features -> v_c.
  out = Output{};
  for (int i = 0; i < count; ++i)
    if (Usable(points[i])) ++out.num_used;
  if (out.num_used >= kMinPoints) out.servoing = SolveIbvs(points, count, gains.gain, out.v_c);
  if (!out.servoing)
    for (double& v : out.v_c) v = 0.0;

  // 3. v_ref in W.
  double R[3][3];
  RotationFromQuaternion(state.q_WB, R);
  double v_B[3];
  Rotate(vehicle.R_BC, out.v_c, v_B);
  double* v_ref = out.v_ref_W_mps;
  Rotate(R, v_B, v_ref);
  const double n = std::sqrt(v_ref[0] * v_ref[0] + v_ref[1] * v_ref[1] + v_ref[2] * v_ref[2]);
  if (n > gains.max_speed_mps) {
    const double k = gains.max_speed_mps / n;
    for (int i = 0; i < 3; ++i) v_ref[i] = v_ref[i] * k;
  }

  // 4. Specific force and thrust.
  const double m = vehicle.mass_kg;
  const double g = vehicle.gravity_mps2;
  double f[3];
  for (int i = 0; i < 3; ++i) f[i] = gains.kv * (v_ref[i] - state.v_W_mps[i]);
  f[2] = f[2] + g;
  const double thrust = Clamp(m * (f[0] * R[0][2] + f[1] * R[1][2] + f[2] * R[2][2]), 0.0, 2.0 * m * g);

  // 5. Attitude reference in the heading frame.
  const double cp = std::cos(state.rpy_rad[2]);
  const double sp = std::sin(state.rpy_rad[2]);
  const double fx = cp * f[0] + sp * f[1];
  const double fy = -sp * f[0] + cp * f[1];
  const double att_ref[3] = {
      Clamp(std::atan2(-fy, std::sqrt(fx * fx + f[2] * f[2])), -gains.max_tilt_rad, gains.max_tilt_rad),
      Clamp(std::atan2(fx, f[2]), -gains.max_tilt_rad, gains.max_tilt_rad),
      state.goal_yaw_rad,
  };

  // 6. PD attitude.
  for (int i = 0; i < 3; ++i) {
    const double e = std::remainder(att_ref[i] - state.rpy_rad[i], kTwoPi);
    out.wrench[i] = vehicle.inertia_kgm2[i] * (gains.kp_att[i] * e - gains.kd_att[i] * state.omega_B_radps[i]);
  }
  out.wrench[3] = thrust;
}

}  // namespace ibvs_pd
