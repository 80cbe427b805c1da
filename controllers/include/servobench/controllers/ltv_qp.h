// A linear time-varying (LTV) MPC quadratic program and its structured
// solver, for the `ibvs_ltv_mpc` controller (ltv_mpc.h).
//
//   min  sum_{k=0}^{N-1} [ 1/2 z_k^T Q_k z_k + q_k^T z_k + 1/2 u_k^T R_k u_k + r_k^T u_k ]
//        + 1/2 z_N^T Q_N z_N + q_N^T z_N  +  sum_{soft rows} rho_r max(0, -g_r)
//   s.t. z_{k+1} = A_k z_k + B_k u_k + c_k,  z_0 given
//        g_r(z, u) = a_r^T (z_k or u_k) + e_r >= 0   for the hard rows
//
// Every row touches one stage, and at most two entries of z_k or of u_k
// (a state box, an input box, |tau_xy| <= nu_z a_l / 4, a feature's image
// bound): enough for the constraints of the controller, and O(1) to evaluate.
// The soft rows carry the exact L1 penalty: when the hard problem is feasible
// and rho exceeds its multipliers, the solution is the hard one; otherwise the
// QP still has a solution, which violates the soft rows as little as the
// weight rho makes worthwhile.
//
// Solver (the structure of mpc_qp.h, extended to time-varying stages):
// 1. A time-varying Riccati recursion factors the unconstrained problem
//    (P_k, K_k for every stage: O(N n^3)); its affine pass gives the
//    unconstrained optimum in O(N n^2). If no row is violated, that is the
//    answer (KKT holds with zero multipliers).
// 2. Otherwise a dual active-set method (Goldfarb & Idnani 1983) in range-
//    space form adds the most violated row. The products H^-1 n_r it needs
//    (H the Hessian of the problem in the inputs, n_r a row's normal) are
//    affine Riccati passes with the row as the only linear term: O(N n^2)
//    each, from the same factorization, so nothing of size (4N)^2 is ever
//    formed. The Cholesky factor of the working set's Gram matrix N^T H^-1 N
//    (size = active rows) is updated per added row (one new row) and per
//    dropped row (Givens rotations), and the primal iterate is assembled as
//    x_base + sum_j lambda_j H^-1 n_j once per added row. A soft row's
//    multiplier is capped at its rho (the dual of the L1 penalty is the box
//    0 <= lambda <= rho); a row that reaches the cap stays at it ("elastic":
//    allowed to be violated, a fixed linear cost term in x_base); an elastic
//    row that later becomes satisfied enters as its mirror (-g >= 0,
//    multiplier mu = rho - lambda), which brings lambda back down.
// 3. Warm start (initial_elastic): the previous solve's elastic rows start
//    elastic, and its working-set rows enter with their passes and the
//    multipliers that make them active together (WarmWorkingSet in Solve).
//
// Sizes: up to kLtvMaxStates states. All matrices are Eigen types with that
// compile-time bound (storage inside the object), and every buffer is sized
// in the constructor: Solve() allocates nothing.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>

#include "servobench/controllers/quadrotor_model.h"

namespace servobench::controllers {

inline constexpr int kLtvMaxPoints = 8;
inline constexpr int kLtvMaxStates = kNx + 2 * kLtvMaxPoints;

using LtvVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kLtvMaxStates, 1>;
using LtvMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kLtvMaxStates, kLtvMaxStates>;
using LtvInputMatrix = Eigen::Matrix<double, Eigen::Dynamic, kNu, 0, kLtvMaxStates, kNu>;
using LtvGain = Eigen::Matrix<double, kNu, Eigen::Dynamic, 0, kNu, kLtvMaxStates>;

// The nonzero entries of a small matrix, for products that skip its zeros
// (the hover model's A11 and B1 are mostly zero: 16 of 81 and 9 of 36).
// Entries in column-major order, so a product sums in the order of the dense one.
template <int Cap>
struct LtvSparseBlock {
  std::array<int, Cap> row{}, col{};
  std::array<double, Cap> value{};
  int count = 0;
  template <typename M>
  void Set(const M& m) {
    count = 0;
    for (int j = 0; j < m.cols(); ++j)
      for (int i = 0; i < m.rows(); ++i)
        if (m(i, j) != 0.0) row[count] = i, col[count] = j, value[count] = m(i, j), ++count;
  }
  template <typename X, typename Out>
  void MultiplyAdd(const X& x, Out&& out) const {  // out += M X
    for (int e = 0; e < count; ++e) out.row(row[e]) += value[e] * x.row(col[e]);
  }
  template <typename X, typename Out>
  void RightMultiplyAdd(const X& x, Out&& out) const {  // out += X M
    for (int e = 0; e < count; ++e) out.col(col[e]) += value[e] * x.col(row[e]);
  }
  template <typename X, typename Out>
  void TransposeMultiplyAdd(const X& x, Out&& out) const {  // out += M^T X
    for (int e = 0; e < count; ++e) out.row(col[e]) += value[e] * x.row(row[e]);
  }
};

// Stage k of the problem. A, B, c, R, r are unused at k = N; the k = 0 state
// cost is a constant (z_0 is given) and does not change the minimiser.
struct LtvStage {
  LtvMatrix A;
  LtvInputMatrix B;
  LtvVector c;
  LtvMatrix Q;  // symmetric positive semidefinite
  LtvVector q;
  Eigen::Matrix<double, kNu, kNu> R = Eigen::Matrix<double, kNu, kNu>::Identity();  // positive definite
  Input r = Input::Zero();
};

// g = coef[0] var[index[0]] (+ coef[1] var[index[1]]) + constant >= 0, with
// var = u_k (on_input) or z_k. State rows need stage >= 1.
struct LtvRow {
  int stage = 0;
  bool on_input = false;
  int count = 1;  // entries used: 1 or 2
  std::array<int, 2> index{0, 0};
  std::array<double, 2> coef{0.0, 0.0};
  double constant = 0.0;
  bool soft = false;  // exact L1 penalty instead of a hard constraint
  double weight = 0.0;  // the soft row's rho; 0: LtvQpOptions::soft_weight
  int tag = 0;        // the caller's row kind, for reporting
};

// LtvQp::initial_elastic() flags (bits).
inline constexpr char kLtvWarmElastic = 1;
inline constexpr char kLtvWarmActive = 2;

struct LtvQpOptions {
  double soft_weight = 1e3;             // rho of the L1 penalty
  int max_iterations = 500;             // active-set steps per solve
  int max_working_set = 64;             // rows in the working set at once
  double feasibility_tolerance = 1e-9;  // on row values
  // Structure the factorization may use: with b = driven_states in [1, nz),
  // the caller promises that every A_k is block lower triangular,
  // A_k = [[A11 (b x b), 0], [A21, A22]], and that B_k's rows b.. are zero
  // (the inputs drive the first b states, which the others do not feed back
  // into: the vehicle and the image features of ltv_mpc.h). 0: dense A_k, B_k.
  int driven_states = 0;
  // With driven_states: the caller also promises that A22 is block diagonal
  // with square blocks of this size (ltv_mpc.h: 2, one block per image point,
  // whose rate depends on its own coordinates only). 0: A22 dense. Ignored
  // unless it divides nz - driven_states.
  int undriven_block = 0;
};

struct LtvSolution {
  enum class Status { kSolved, kMaxIterations, kInfeasible, kNumericalError };
  Status status = Status::kSolved;
  std::vector<LtvVector> z;  // z_0..z_N
  std::vector<Input> u;      // u_0..u_{N-1}
  int iterations = 0;        // active-set steps, each row of the warm working set counted as one
  double objective = 0.0;    // the cost above, penalty included
  // Rows in the working set (active, multiplier > 0 allowed) and the elastic
  // soft rows, as row indices into LtvQp::rows() with their multipliers.
  std::vector<int> active_rows;
  std::vector<double> active_multipliers;
  std::vector<int> elastic_rows;        // soft rows at lambda = rho
  double max_soft_violation = 0.0;      // max over soft rows of max(0, -g)
  int kkt_elastic_slack = 0;            // elastic rows left with g > tolerance (0 unless the solve stopped early)
};
std::string_view ToString(LtvSolution::Status status);

class LtvQp {
 public:
  // num_states <= kLtvMaxStates, horizon >= 1; rows() may hold up to max_rows.
  LtvQp(int num_states, int horizon, int max_rows, const LtvQpOptions& options);

  [[nodiscard]] int num_states() const { return nz_; }
  [[nodiscard]] int horizon() const { return N_; }
  // The problem data, filled by the caller before each Solve (sizes are set).
  std::vector<LtvStage>& stages() { return stages_; }  // N + 1
  LtvVector& z0() { return z0_; }
  // Rows: clear() and push_back() up to max_rows (no allocation).
  std::vector<LtvRow>& rows() { return rows_; }
  [[nodiscard]] const std::vector<LtvStage>& stages() const { return stages_; }
  [[nodiscard]] const LtvVector& z0() const { return z0_; }
  [[nodiscard]] const std::vector<LtvRow>& rows() const { return rows_; }
  [[nodiscard]] const LtvQpOptions& options() const { return options_; }

  // Warm start, one entry per row (size: max_rows; the caller sets them
  // before Solve, e.g. from the last solve shifted one stage, see
  // WarmStartFlags). The name predates kLtvWarmActive. kLtvWarmElastic on a soft row starts it elastic, at lambda =
  // rho, as a linear cost term; kLtvWarmActive starts the row in the working
  // set (with kLtvWarmElastic: its mirror), with the multipliers that make the
  // flagged rows active together, dropping those that come out of their box.
  // A wrong guess costs iterations, not optimality: a flagged elastic row that
  // is satisfied enters as its mirror and leaves, a working-set row with the
  // wrong sign is dropped. Solve() clears nothing here; all zero: a cold start.
  std::vector<char>& initial_elastic() { return initial_elastic_; }
  // The flags above that reproduce the last solution's elastic rows and
  // working set (flags is resized to rows().size(); no allocation once it has
  // that capacity).
  void WarmStartFlags(std::vector<char>& flags) const;

  const LtvSolution& Solve();
  [[nodiscard]] const LtvSolution& solution() const { return sol_; }
  // Row value g_r on the last solution (tests, reporting).
  [[nodiscard]] double RowValue(int row) const { return g_[static_cast<std::size_t>(row)]; }
  // The L1 price of soft row `row` (its own weight, else the options').
  [[nodiscard]] double Rho(int row) const {
    const double w = rows_[static_cast<std::size_t>(row)].weight;
    return w > 0.0 ? w : options_.soft_weight;
  }

 private:
  struct Trajectory {
    Eigen::MatrixXd u;  // kNu x N
    Eigen::MatrixXd z;  // nz x (N + 1)
  };
  // The Riccati passes (ltv_qp_riccati.cc), each on NZ states (Dispatch:
  // a compile-time size for ltv_mpc.h's structure, else Eigen::Dynamic).
  bool Factor();
  void AffinePass(Trajectory& out);
  void DirectionPass(int row, Trajectory& out);
  void DirectionPasses(int count, int first);  // H^-1 n of batch_[0..count) into w_[first..]
  [[nodiscard]] double StageCosts() const;  // of the solution sol_.z, sol_.u
  template <typename F>
  decltype(auto) Dispatch(F&& f) const;
  template <int NZ>
  bool FactorT();
  template <int NZ>
  void AffinePassT(Trajectory& out);
  template <int NZ>
  void DirectionPassT(int row, Trajectory& out);
  template <int NZ>
  void DirectionPassesT(int count, int first);
  template <int NZ>
  [[nodiscard]] double StageCostsT() const;
  template <int NZ>
  void ForwardPassT(bool affine, int k_top, Trajectory& out) const;
  template <int NZ, typename In, typename Out>
  void MulA(int k, const In& z, Out&& out) const;
  template <int NZ, typename In, typename Out>
  void MulAT(int k, const In& w, Out&& out) const;
  template <int NZ, typename In, typename Out>
  void AddB1(int k, const In& u, Out&& out) const;  // out.top(b) += B1_k u
  template <int NZ, typename In, typename Out>
  void MulB1T(int k, const In& w, Out&& out) const;  // out = B1_k^T w.top(b)
  void AddRowTerm(int row, double multiplier);
  void ElasticBasePass();
  void AssemblePrimal(double lambda_p);
  [[nodiscard]] double RowLinear(const LtvRow& row, const Trajectory& t) const;
  void EvaluateRows();
  void EvaluateRowsAt(const Trajectory& t);
  void WarmWorkingSet();
  [[nodiscard]] int FarthestOutOfBox(const Eigen::VectorXd& lambda, int m) const;
  int MostViolatedRow(double* sign) const;
  bool AddRow(int p, double sign);  // false: stop (status set)
  double PartialStep(const Eigen::VectorXd& r, int m, int* l, bool* to_cap) const;
  void SolveGram(int m, const Eigen::VectorXd& a, Eigen::VectorXd& r);
  void DropRow(int l);
  void Finish();

  int nz_, N_;
  int nb_;  // driven states (LtvQpOptions::driven_states; nz_ when dense)
  int db_;  // block size of A22 (LtvQpOptions::undriven_block; 0: dense)
  LtvQpOptions options_;
  std::vector<LtvStage> stages_;
  LtvVector z0_;
  std::vector<LtvRow> rows_;
  // Riccati factorization: u_k = K_k z_k + kff_k.
  std::vector<LtvGain> K_;
  std::vector<Eigen::Matrix<double, kNu, kNu>> Sinv_;
  std::vector<LtvMatrix> P_;          // P_0..P_N
  std::vector<LtvInputMatrix> PB_;    // P_{k+1} B_k
  // The nonzeros of A11 and B1 per stage, for the compile-time passes
  // (kNx driven states; FactorT fills them).
  std::vector<LtvSparseBlock<kNx * kNx>> a11_;
  std::vector<LtvSparseBlock<kNx * kNu>> b1_;
  LtvMatrix PA_;                      // P_{k+1} A_k (scratch)
  LtvGain BtPA_;                      // B_k^T P_{k+1} A_k (scratch)
  std::vector<LtvVector> Pc_;         // P_{k+1} c_k (FactorT, for the affine passes)
  std::vector<LtvVector> p_;          // affine pass: linear value-function term
  std::vector<Input> kff_;
  // Linear terms the multipliers add to the cost: -sum lambda_r a_r (AffinePass).
  std::vector<LtvVector> q_rows_;
  std::vector<Input> r_rows_;
  // Active set.
  Trajectory x_;                      // current primal iterate: x_base_ + sum lambda_j w_j
  Trajectory x_base_;                 // H^-1 (N_elastic rho - q): no working-set row
  Trajectory w_new_;                  // H^-1 n_p of the row being added
  std::vector<Trajectory> w_;         // H^-1 n_j of the working set
  std::vector<int> active_;           // row index per working-set position
  std::vector<double> sign_;          // +1: the row; -1: the mirror of an elastic row
  Eigen::VectorXd lambda_;            // multipliers per position
  Eigen::MatrixXd chol_;              // Cholesky factor L of N_A^T H^-1 N_A, updated per add/drop
  Eigen::VectorXd a_, y_, r_;         // a = N_A^T H^-1 n_p, y = L^-1 a, r = L^-T y
  // DirectionPasses: the rows of one batch, their column order, and the
  // n x W (kNu x W) right-hand sides; kff per stage in kNu x W blocks.
  std::vector<int> batch_, order_;
  Eigen::MatrixXd multi_pn_, multi_w_, multi_z_, multi_u_, multi_kff_;
  std::vector<double> g_;
  std::vector<char> in_set_, elastic_, initial_elastic_;
  int m_ = 0;
  int pending_row_ = 0;          // AddRow's row p and its sign, for AssemblePrimal's lambda_p term
  double pending_sign_ = 1.0;
  LtvSolution sol_;
};

}  // namespace servobench::controllers
