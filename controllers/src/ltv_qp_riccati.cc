// The Riccati side of LtvQp (ltv_qp.h): the backward recursion that factors
// the unconstrained problem, the affine pass that solves it, and the
// direction passes H^-1 n of the active set. The active set is in ltv_qp.cc.
//
// Every pass is one template on the number of states NZ. NZ = Eigen::Dynamic
// takes any structure (LtvQpOptions::driven_states, undriven_block) with the
// sizes at run time; ltv_mpc.h's structure (kNx driven states, A22 in 2 x 2
// blocks) with 4 feature points runs on NZ = kNx + 8 fixed at compile time, where Eigen unrolls
// and vectorises every product at its size. Products are coefficient-based
// (lazyProduct): at these sizes Eigen's blocked GEMM/GEMV path costs more in
// packing than in arithmetic. Both share the storage of the members
// (LtvMatrix & co. store nz x nz contiguously), mapped at the compile-time size.
#include <algorithm>
#include <array>
#include <type_traits>

#include <Eigen/Cholesky>

#include "servobench/controllers/ltv_qp.h"

namespace servobench::controllers {
namespace {

// Compile-time block sizes of a pass on NZ states: B driven, F others, D
// the size of A22's blocks (all Dynamic when NZ is).
template <int NZ>
struct Sizes {
  static constexpr bool kFixed = NZ != Eigen::Dynamic;
  static constexpr int B = kFixed ? kNx : Eigen::Dynamic;
  static constexpr int F = kFixed ? NZ - kNx : Eigen::Dynamic;
  static constexpr int D = kFixed ? 2 : Eigen::Dynamic;
  static constexpr int Max = kFixed ? NZ : kLtvMaxStates;
  using Vec = Eigen::Matrix<double, NZ, 1, 0, Max, 1>;
  using Mat = Eigen::Matrix<double, NZ, NZ, 0, Max, Max>;
  using Mat4 = Eigen::Matrix<double, NZ, kNu, 0, Max, kNu>;  // P B
  using Gain = Eigen::Matrix<double, kNu, NZ, 0, kNu, Max>;  // K
};

template <typename T>
Eigen::Map<T> MapAs(double* data, int rows, int cols) {
  return Eigen::Map<T>(data, rows, cols);
}
template <typename T>
Eigen::Map<const T> MapAs(const double* data, int rows, int cols) {
  return Eigen::Map<const T>(data, rows, cols);
}

}  // namespace

// out = A_k z, out = A_k^T w, A = [[A11, 0], [A21, A22]], A22 block diagonal
// in blocks of d (d = f: one dense block; f = 0: A = A11 dense). z, w and
// out are vectors or n x m matrices (DirectionPassesT: one column per row).
// On the compile-time size, A11 through its nonzeros (a11_, set by FactorT).
template <int NZ, typename In, typename Out>
void LtvQp::MulA(int k, const In& z, Out&& out) const {
  using Z = Sizes<NZ>;
  const int b = nb_, f = nz_ - nb_, d = db_ > 0 ? db_ : f;
  const auto A = MapAs<typename Z::Mat>(stages_[k].A.data(), nz_, nz_);
  if constexpr (Z::kFixed) {
    out.template topRows<Z::B>(b).setZero();
    a11_[k].MultiplyAdd(z.template topRows<Z::B>(b), out.template topRows<Z::B>(b));
  } else {
    out.template topRows<Z::B>(b).noalias() =
        A.template topLeftCorner<Z::B, Z::B>(b, b).lazyProduct(z.template topRows<Z::B>(b));
  }
  if (f == 0) return;
  out.template middleRows<Z::F>(b, f).noalias() =
      A.template bottomLeftCorner<Z::F, Z::B>(f, b).lazyProduct(z.template topRows<Z::B>(b));
  for (int j = b; j < nz_; j += d)
    out.template middleRows<Z::D>(j, d).noalias() +=
        A.template block<Z::D, Z::D>(j, j, d, d).lazyProduct(z.template middleRows<Z::D>(j, d));
}

template <int NZ, typename In, typename Out>
void LtvQp::MulAT(int k, const In& w, Out&& out) const {
  using Z = Sizes<NZ>;
  const int b = nb_, f = nz_ - nb_, d = db_ > 0 ? db_ : f;
  const auto A = MapAs<typename Z::Mat>(stages_[k].A.data(), nz_, nz_);
  if constexpr (Z::kFixed) {
    out.template topRows<Z::B>(b).setZero();
    a11_[k].TransposeMultiplyAdd(w.template topRows<Z::B>(b), out.template topRows<Z::B>(b));
  } else {
    out.template topRows<Z::B>(b).noalias() =
        A.template topLeftCorner<Z::B, Z::B>(b, b).transpose().lazyProduct(w.template topRows<Z::B>(b));
  }
  if (f == 0) return;
  out.template topRows<Z::B>(b).noalias() +=
      A.template bottomLeftCorner<Z::F, Z::B>(f, b).transpose().lazyProduct(w.template middleRows<Z::F>(b, f));
  for (int j = b; j < nz_; j += d)
    out.template middleRows<Z::D>(j, d).noalias() =
        A.template block<Z::D, Z::D>(j, j, d, d).transpose().lazyProduct(w.template middleRows<Z::D>(j, d));
}

// out.top(b) += B1_k u and out = B1_k^T w.top(b) (u, out: vectors or
// kNu x m / n x m matrices), through B1's nonzeros on the compile-time size.
template <int NZ, typename In, typename Out>
void LtvQp::AddB1(int k, const In& u, Out&& out) const {
  using Z = Sizes<NZ>;
  if constexpr (Z::kFixed) {
    b1_[k].MultiplyAdd(u, out.template topRows<Z::B>(nb_));
  } else {
    out.template topRows<Z::B>(nb_).noalias() +=
        MapAs<typename Z::Mat4>(stages_[k].B.data(), nz_, kNu).template topRows<Z::B>(nb_).lazyProduct(u);
  }
}

template <int NZ, typename In, typename Out>
void LtvQp::MulB1T(int k, const In& w, Out&& out) const {
  using Z = Sizes<NZ>;
  if constexpr (Z::kFixed) {
    out.setZero();
    b1_[k].TransposeMultiplyAdd(w.template topRows<Z::B>(nb_), out);
  } else {
    out.noalias() = MapAs<typename Z::Mat4>(stages_[k].B.data(), nz_, kNu)
                        .template topRows<Z::B>(nb_)
                        .transpose()
                        .lazyProduct(w.template topRows<Z::B>(nb_));
  }
}

// Backward Riccati recursion of the time-varying problem (stage k uses P_{k+1}):
//   S = R + B^T P B, K = -S^-1 B^T P A, P_k = Q + A^T P A + A^T P B K,
// with the products on the blocks (b driven states, f = nz - b others):
//   P B = P.left(b) B1,  P A = [P.left(b) A11 + P.right(f) A21, P.right(f) A22],
//   A^T M = [A11^T M.top(b) + A21^T M.bottom(f); A22^T M.bottom(f)],  B^T M = B1^T M.top(b),
// A22 block by block, A11 and B1 through their nonzero entries, and of P_k
// only what its symmetry does not give.
template <int NZ>
bool LtvQp::FactorT() {
  using Z = Sizes<NZ>;
  using Mat = typename Z::Mat;
  const int b = nb_, f = nz_ - nb_, d = db_ > 0 ? db_ : f, n = nz_;
  MapAs<Mat>(P_[N_].data(), n, n) = 0.5 * (stages_[N_].Q + stages_[N_].Q.transpose());
  auto PA = MapAs<Mat>(PA_.data(), n, n);
  auto BtPA = MapAs<typename Z::Gain>(BtPA_.data(), kNu, n);
  struct None {};
  std::conditional_t<Z::kFixed, None, LtvSparseBlock<kLtvMaxStates * kNu>> b1_local;
  std::conditional_t<Z::kFixed, None, LtvSparseBlock<kLtvMaxStates * kLtvMaxStates>> a11_local;
  for (int k = N_ - 1; k >= 0; --k) {
    const LtvStage& s = stages_[k];
    const auto P = MapAs<Mat>(P_[k + 1].data(), n, n);
    const auto A = MapAs<Mat>(s.A.data(), n, n);
    // A11's and B1's nonzeros: kept per stage for the compile-time passes
    // (a11_, b1_), on the stack for the run-time-size ones (any b <= nz).
    const auto& B1 = [&]() -> const auto& {
      if constexpr (Z::kFixed) {
        b1_[k].Set(s.B.topRows(b));
        return b1_[k];
      } else {
        b1_local.Set(s.B.topRows(b));
        return b1_local;
      }
    }();
    const auto& A11 = [&]() -> const auto& {
      if constexpr (Z::kFixed) {
        a11_[k].Set(A.template topLeftCorner<Z::B, Z::B>(b, b));
        return a11_[k];
      } else {
        a11_local.Set(A.template topLeftCorner<Z::B, Z::B>(b, b));
        return a11_local;
      }
    }();
    auto PB = MapAs<typename Z::Mat4>(PB_[k].data(), n, kNu);
    PB.setZero();
    B1.RightMultiplyAdd(P.template leftCols<Z::B>(b), PB);
    Eigen::Matrix<double, kNu, kNu> S = s.R;
    B1.TransposeMultiplyAdd(PB.template topRows<Z::B>(b), S);
    const Eigen::LLT<Eigen::Matrix<double, kNu, kNu>> llt(S);
    if (llt.info() != Eigen::Success) return false;
    Sinv_[k] = llt.solve(Eigen::Matrix<double, kNu, kNu>::Identity());
    // PA's left columns: the dense A21 product assigned, then A11's nonzeros added.
    if (f > 0) {
      PA.template leftCols<Z::B>(b).noalias() =
          P.template rightCols<Z::F>(f).lazyProduct(A.template bottomLeftCorner<Z::F, Z::B>(f, b));
    } else {
      PA.template leftCols<Z::B>(b).setZero();
    }
    A11.RightMultiplyAdd(P.template leftCols<Z::B>(b), PA.template leftCols<Z::B>(b));
    if (f > 0) {
      for (int j = b; j < n; j += d)
        PA.template middleCols<Z::D>(j, d).noalias() =
            P.template middleCols<Z::D>(j, d).lazyProduct(A.template block<Z::D, Z::D>(j, j, d, d));
    }
    BtPA.setZero();
    B1.TransposeMultiplyAdd(PA.template topRows<Z::B>(b), BtPA);
    auto K = MapAs<typename Z::Gain>(K_[k].data(), kNu, n);
    K.noalias() = -Sinv_[k].lazyProduct(BtPA);
    // P c: ltv_mpc.h's c_k has a zero vehicle part (the hover model is exact
    // there); the product then skips those columns (the same sums in the same order).
    const auto c = MapAs<typename Z::Vec>(s.c.data(), n, 1);
    if (f > 0 && c.template segment<Z::B>(0, b).isZero(0.0)) {
      MapAs<typename Z::Vec>(Pc_[k].data(), n, 1).noalias() = P.template rightCols<Z::F>(f).lazyProduct(c.template segment<Z::F>(b, f));
    } else {
      MapAs<typename Z::Vec>(Pc_[k].data(), n, 1).noalias() = P.lazyProduct(c);
    }
    // P_k is symmetric: its top-right block is the transpose of its
    // bottom-left one, so the top rows are formed on the left b columns only.
    auto Pk = MapAs<Mat>(P_[k].data(), n, n);
    const auto Q = MapAs<Mat>(s.Q.data(), n, n);
    auto P11 = Pk.template topLeftCorner<Z::B, Z::B>(b, b);
    P11 = Q.template topLeftCorner<Z::B, Z::B>(b, b);
    A11.TransposeMultiplyAdd(PA.template topLeftCorner<Z::B, Z::B>(b, b), P11);
    P11.noalias() += BtPA.template leftCols<Z::B>(b).transpose().lazyProduct(K.template leftCols<Z::B>(b));
    if (f > 0) {
      P11.noalias() += A.template bottomLeftCorner<Z::F, Z::B>(f, b).transpose().lazyProduct(
          PA.template bottomLeftCorner<Z::F, Z::B>(f, b));
      auto Pbottom = Pk.template bottomRows<Z::F>(f);
      Pbottom = Q.template bottomRows<Z::F>(f);
      for (int j = b; j < n; j += d)
        Pk.template middleRows<Z::D>(j, d).noalias() +=
            A.template block<Z::D, Z::D>(j, j, d, d).transpose().lazyProduct(PA.template middleRows<Z::D>(j, d));
      Pbottom.noalias() += BtPA.template rightCols<Z::F>(f).transpose().lazyProduct(K);
      Pk.template topRightCorner<Z::B, Z::F>(b, f) = Pk.template bottomLeftCorner<Z::F, Z::B>(f, b).transpose();
      auto P22 = Pk.template bottomRightCorner<Z::F, Z::F>(f, f);
      P22 = 0.5 * (P22 + P22.transpose()).eval();
    }
    P11 = 0.5 * (P11 + P11.transpose()).eval();
  }
  return P_[0].allFinite();
}

// Affine pass with the problem's linear terms plus those of the multipliers
// (q_rows_, r_rows_): V_k(z) = 1/2 z^T P_k z + p_k^T z,
//   w = p' + P c,  kff = -S^-1 (r + B^T w),  p_k = q + A^T (w + P B kff).
// P_{k+1} c_k does not change within a solve: FactorT stores it (Pc_), so
// the passes that assemble the primal point (AssemblePrimal) skip it.
// (The textbook p_k = q + K^T (R kff + r) + (A + B K)^T (P (B kff + c) + p')
// is the same: its K^T term is K^T (S kff + r + B^T w) = 0.)
template <int NZ>
void LtvQp::AffinePassT(Trajectory& out) {
  using Z = Sizes<NZ>;
  const int n = nz_;
  p_[N_] = stages_[N_].q + q_rows_[N_];
  typename Z::Vec w, next;
  w.resize(n), next.resize(n);
  for (int k = N_ - 1; k >= 0; --k) {
    const LtvStage& s = stages_[k];
    const Input r = s.r + r_rows_[k];
    w = MapAs<typename Z::Vec>(p_[k + 1].data(), n, 1);
    w += MapAs<typename Z::Vec>(Pc_[k].data(), n, 1);
    Input btw;
    MulB1T<NZ>(k, w, btw);
    kff_[k].noalias() = -Sinv_[k].lazyProduct(r + btw);
    w.noalias() += MapAs<typename Z::Mat4>(PB_[k].data(), n, kNu).lazyProduct(kff_[k]);
    MulAT<NZ>(k, w, next);
    p_[k] = s.q + q_rows_[k];
    p_[k] += next;
  }
  ForwardPassT<NZ>(true, N_ - 1, out);
}

// The roll-out from z_0 (affine) or 0: u_k = K_k z_k (+ kff_k for k <= k_top),
// z_{k+1} = A_k z_k + B_k u_k (+ c_k).
template <int NZ>
void LtvQp::ForwardPassT(bool affine, int k_top, Trajectory& out) const {
  using Z = Sizes<NZ>;
  const int n = nz_;
  typename Z::Vec zk, next;
  zk.resize(n), next.resize(n);
  if (affine) {
    zk = MapAs<typename Z::Vec>(z0_.data(), n, 1);
  } else {
    zk.setZero();
  }
  out.z.col(0) = zk;
  for (int k = 0; k < N_; ++k) {
    const LtvStage& s = stages_[k];
    Input uk;
    uk.noalias() = MapAs<typename Z::Gain>(K_[k].data(), kNu, n).lazyProduct(zk);
    if (k <= k_top) uk += kff_[k];
    out.u.col(k) = uk;
    MulA<NZ>(k, zk, next);
    AddB1<NZ>(k, uk, next);
    if (affine) next += MapAs<typename Z::Vec>(s.c.data(), n, 1);
    zk = next;
    out.z.col(k + 1) = zk;
  }
}

// H^-1 n for row `row`: the minimiser of 1/2 v^T H v - n^T v, i.e. the affine
// pass with z_0 = 0, c = 0 and the row as the only linear term (-n at its
// stage). Stages after the row's contribute nothing to the backward pass.
template <int NZ>
void LtvQp::DirectionPassT(int row, Trajectory& out) {
  using Z = Sizes<NZ>;
  const int n = nz_;
  const LtvRow& rw = rows_[row];
  const int kr = rw.stage;
  typename Z::Vec pn = Z::Vec::Zero(n), w;
  w.resize(n);
  int k_top = kr - 1;  // last stage with a feedforward term
  if (rw.on_input) {
    Input r = Input::Zero();
    for (int i = 0; i < rw.count; ++i) r[rw.index[i]] -= rw.coef[i];
    kff_[kr].noalias() = -Sinv_[kr] * r;
    w.noalias() = MapAs<typename Z::Mat4>(PB_[kr].data(), n, kNu).lazyProduct(kff_[kr]);
    MulAT<NZ>(kr, w, pn);
    k_top = kr;
  } else {
    for (int i = 0; i < rw.count; ++i) pn[rw.index[i]] -= rw.coef[i];
  }
  for (int k = kr - 1; k >= 0; --k) {
    Input btw;
    MulB1T<NZ>(k, pn, btw);
    kff_[k].noalias() = -Sinv_[k].lazyProduct(btw);
    w = pn;
    w.noalias() += MapAs<typename Z::Mat4>(PB_[k].data(), n, kNu).lazyProduct(kff_[k]);
    MulAT<NZ>(k, w, pn);
  }
  ForwardPassT<NZ>(false, k_top, out);
}

// H^-1 n for the rows batch_[0..count) at once, into w_[first + j]: the
// passes of DirectionPassT on an n x count matrix of right-hand sides, one
// column per row, so every product is a small matrix product across the
// columns instead of count matrix-vector products. The columns are ordered
// by the last stage with a feedforward term (top: the row's stage for an
// input row, one before it for a state row), latest first: at stage k the
// columns with top >= k are a leading block, and only those are carried
// (a column contributes nothing before its row's stage). The arithmetic per
// column is that of DirectionPassT (the same up to the order of the sums).
template <int NZ>
void LtvQp::DirectionPassesT(int count, int first) {
  using Z = Sizes<NZ>;
  using Cols = Eigen::Matrix<double, NZ, Eigen::Dynamic>;
  using InputCols = Eigen::Matrix<double, kNu, Eigen::Dynamic>;
  const int n = nz_, W = options_.max_working_set;
  auto top = [&](int j) { const LtvRow& r = rows_[batch_[j]]; return r.on_input ? r.stage : r.stage - 1; };
  for (int j = 0; j < count; ++j) order_[j] = j;
  std::sort(order_.begin(), order_.begin() + count, [&](int x, int y) { return top(x) > top(y) || (top(x) == top(y) && x < y); });
  auto PN = MapAs<Cols>(multi_pn_.data(), n, count);
  auto Wm = MapAs<Cols>(multi_w_.data(), n, count);
  auto RHS = MapAs<InputCols>(multi_u_.data(), kNu, count);
  PN.setZero();
  int c = 0;  // columns started: top >= k
  for (int k = top(order_[0]); k >= 0; --k) {
    const int c0 = c;
    while (c < count && top(order_[c]) == k) ++c;
    // The rows joining here: -n as p_{k+1} (a state row at stage k + 1) or as
    // the linear input term r_k (an input row at stage k).
    for (int i = c0; i < c; ++i) {
      const LtvRow& rw = rows_[batch_[order_[i]]];
      if (!rw.on_input)
        for (int e = 0; e < rw.count; ++e) PN(rw.index[e], i) -= rw.coef[e];
    }
    auto rhs = RHS.leftCols(c);
    MulB1T<NZ>(k, PN.leftCols(c), rhs);
    for (int i = c0; i < c; ++i) {
      const LtvRow& rw = rows_[batch_[order_[i]]];
      if (rw.on_input)
        for (int e = 0; e < rw.count; ++e) rhs(rw.index[e], i) -= rw.coef[e];
    }
    auto KFF = MapAs<InputCols>(multi_kff_.data() + static_cast<std::ptrdiff_t>(kNu) * W * k, kNu, c);
    KFF.noalias() = -Sinv_[k].lazyProduct(rhs);
    auto w = Wm.leftCols(c);
    w = PN.leftCols(c);
    w.noalias() += MapAs<typename Z::Mat4>(PB_[k].data(), n, kNu).lazyProduct(KFF);
    MulAT<NZ>(k, w, PN.leftCols(c));
  }
  // Forward: U_k = K_k Z_k (+ KFF_k on the columns with top >= k), Z_{k+1} = A_k Z_k + B_k U_k.
  auto Zk = MapAs<Cols>(multi_z_.data(), n, count);
  auto U = MapAs<InputCols>(multi_u_.data(), kNu, count);
  Zk.setZero();
  for (int j = 0; j < count; ++j) w_[first + j].z.col(0).setZero();
  c = count;
  for (int k = 0; k < N_; ++k) {
    while (c > 0 && top(order_[c - 1]) < k) --c;
    U.noalias() = MapAs<typename Z::Gain>(K_[k].data(), kNu, n).lazyProduct(Zk);
    U.leftCols(c) += MapAs<InputCols>(multi_kff_.data() + static_cast<std::ptrdiff_t>(kNu) * W * k, kNu, c);
    MulA<NZ>(k, Zk, Wm);
    AddB1<NZ>(k, U, Wm);
    Zk = Wm;
    for (int i = 0; i < count; ++i) {
      Trajectory& t = w_[first + order_[i]];
      t.u.col(k) = U.col(i);
      t.z.col(k + 1) = Zk.col(i);
    }
  }
}

// The quadratic and linear stage costs of the solution, sum_k 1/2 z^T Q z +
// q^T z + 1/2 u^T R u + r^T u (Finish adds the penalty of the soft rows).
template <int NZ>
double LtvQp::StageCostsT() const {
  using Z = Sizes<NZ>;
  const int n = nz_;
  double objective = 0.0;
  for (int k = 0; k <= N_; ++k) {
    const LtvStage& s = stages_[k];
    const auto zk = MapAs<typename Z::Vec>(sol_.z[k].data(), n, 1);
    objective += 0.5 * zk.dot(MapAs<typename Z::Mat>(s.Q.data(), n, n).lazyProduct(zk)) +
                 MapAs<typename Z::Vec>(s.q.data(), n, 1).dot(zk);
    if (k < N_) objective += 0.5 * sol_.u[k].dot(s.R.lazyProduct(sol_.u[k])) + s.r.dot(sol_.u[k]);
  }
  return objective;
}

// ltv_mpc.h's structure with one marker's 4 corners (kNx + 8 = 17 states,
// every shipped scenario) on a compile-time size, anything else on run-time
// sizes: f(std::integral_constant<int, NZ>). One fixed instance only: each
// instance of the four passes, unrolled at its size, costs about half a
// minute of compile time, and the run-time-size passes are at most about 15 %
// slower (docs/ltv_mpc.md, Solver).
template <typename F>
decltype(auto) LtvQp::Dispatch(F&& f) const {
  if (nb_ == kNx && db_ == 2 && nz_ == kNx + 8) return f(std::integral_constant<int, kNx + 8>{});
  return f(std::integral_constant<int, Eigen::Dynamic>{});
}

bool LtvQp::Factor() {
  return Dispatch([&](auto nz) { return FactorT<decltype(nz)::value>(); });
}
void LtvQp::AffinePass(Trajectory& out) {
  Dispatch([&](auto nz) { AffinePassT<decltype(nz)::value>(out); });
}
void LtvQp::DirectionPass(int row, Trajectory& out) {
  Dispatch([&](auto nz) { DirectionPassT<decltype(nz)::value>(row, out); });
}
void LtvQp::DirectionPasses(int count, int first) {
  Dispatch([&](auto nz) { DirectionPassesT<decltype(nz)::value>(count, first); });
}
double LtvQp::StageCosts() const {
  return Dispatch([&](auto nz) { return StageCostsT<decltype(nz)::value>(); });
}

}  // namespace servobench::controllers
