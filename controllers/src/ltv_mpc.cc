#include "servobench/controllers/ltv_mpc.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <string>

#include "servobench/controllers/discretization.h"
#include "servobench/controllers/image_dynamics.h"

namespace servobench::controllers {
namespace {

constexpr double kMinDepthM = 0.05;
constexpr int kInputRowsPerStage = 8;  // BuildRows: (8) and the yaw-torque box  // the roll-out never lets a depth fall below this

double WrapAngle(double a) { return std::remainder(a, 2.0 * std::numbers::pi); }

LtvRow InputRow(int k, int i0, double c0, int i1, double c1, double constant) {
  LtvRow r;
  r.stage = k, r.on_input = true, r.count = c1 == 0.0 ? 1 : 2;
  r.index = {i0, i1}, r.coef = {c0, c1}, r.constant = constant;
  r.tag = static_cast<int>(LtvRowKind::kInput);
  return r;
}

LtvRow StateRow(int k, int index, double coef, double constant, LtvRowKind kind) {
  LtvRow r;
  r.stage = k, r.index = {index, 0}, r.coef = {coef, 0.0}, r.constant = constant, r.soft = true;
  r.tag = static_cast<int>(kind);
  return r;
}

}  // namespace

Status ReadLtvMpcParams(const Params& params, LtvMpcOptions& o) {
  ParamReader r(params, {"horizon", "gain", "feature_weight", "decay_weight", "q_velocity", "q_attitude", "q_rate",
                         "q_u", "terminal_factor", "hold_velocity_weight", "fov_margin_px", "fov_weight", "track_weight",
                         "max_iterations", "iterations", "attitude_weight"});
  if (r.Integer("horizon", o.horizon)) r.Require(o.horizon >= 1 && o.horizon <= 200, "horizon", "must be in [1, 200], got " + std::to_string(o.horizon));
  if (r.Number("gain", o.gain)) r.Positive("gain", o.gain);
  if (r.Number("feature_weight", o.feature_weight)) r.NonNegative("feature_weight", o.feature_weight);
  if (r.Number("decay_weight", o.decay_weight)) r.NonNegative("decay_weight", o.decay_weight);
  if (r.Number("track_weight", o.track_weight)) r.NonNegative("track_weight", o.track_weight);
  auto nonneg3 = [&](std::string_view key, Eigen::Vector3d& v) {
    if (r.Vector<3>(key, v)) r.Require((v.array() >= 0.0).all(), key, "entries must be >= 0");
  };
  nonneg3("q_velocity", o.q_velocity);
  nonneg3("q_attitude", o.q_attitude);
  nonneg3("q_rate", o.q_rate);
  if (r.Vector<kNu>("q_u", o.q_u)) r.Require((o.q_u.array() > 0.0).all(), "q_u", "entries must be > 0 (R positive definite)");
  if (r.Number("terminal_factor", o.terminal_factor)) r.Positive("terminal_factor", o.terminal_factor);
  if (r.Number("hold_velocity_weight", o.hold_velocity_weight)) r.Positive("hold_velocity_weight", o.hold_velocity_weight);
  if (r.Number("fov_margin_px", o.fov_margin_px)) r.InRange("fov_margin_px", o.fov_margin_px, 0.0, 200.0);
  if (r.Number("fov_weight", o.fov_weight)) r.Positive("fov_weight", o.fov_weight);
  if (r.Number("attitude_weight", o.attitude_weight)) r.Positive("attitude_weight", o.attitude_weight);
  if (r.Integer("iterations", o.iterations))
    r.Require(o.iterations >= 1 && o.iterations <= 10, "iterations", "must be in [1, 10], got " + std::to_string(o.iterations));
  if (r.Integer("max_iterations", o.max_iterations))
    r.Require(o.max_iterations >= 1, "max_iterations", "must be >= 1, got " + std::to_string(o.max_iterations));
  if (r.ok() && o.feature_weight == 0.0 && o.decay_weight == 0.0 && o.track_weight == 0.0)
    r.Require(false, "feature_weight", "feature_weight, decay_weight and track_weight are all 0: nothing servos the image");
  return r.status();
}

ControllerType LtvMpcControllerType() {
  ControllerType t;
  t.name = "ibvs_ltv_mpc";
  t.summary = "LTV MPC with the image dynamics inside and a soft field-of-view constraint (the paper's Sec. V)";
  t.level = CommandLevel::kWrench;
  t.validate = [](const Params& p) {
    LtvMpcOptions o;
    return ReadLtvMpcParams(p, o);
  };
  t.create = [](const ControllerConfig& c) -> Result<std::unique_ptr<Controller>> {
    LtvMpcOptions o;
    if (Status s = ReadLtvMpcParams(c.params, o); !s) return Error(s.error().message, SetupFailure::kInvalidOptions);
    if (Status e = c.servo.mpc.Validate(); !e) return Error(e.error().message, SetupFailure::kInvalidOptions);
    if (Status e = c.servo.believed.Validate(); !e) return Error(e.error().message, SetupFailure::kInvalidOptions);
    if (Status e = c.servo.ibvs.Validate(); !e) return Error(e.error().message, SetupFailure::kInvalidOptions);
    return std::unique_ptr<Controller>(std::make_unique<IbvsLtvMpc>(o, c.servo));
  };
  return t;
}

IbvsLtvMpc::IbvsLtvMpc(const LtvMpcOptions& options, const VisualServoOptions& servo)
    : options_(options), servo_(servo) {}

Status IbvsLtvMpc::Reset(const ControllerSetup& setup) {
  setup_ = setup;
  n_ = setup.num_points;
  if (n_ < 1 || n_ > kLtvMaxPoints)
    return Error("ibvs_ltv_mpc: the target has " + std::to_string(n_) + " points; this controller takes 1 to " +
                 std::to_string(kLtvMaxPoints));
  if (static_cast<int>(setup.goal.size()) != n_) return Error("ibvs_ltv_mpc: the goal must hold one entry per point");
  nz_ = kNx + 2 * n_;
  N_ = options_.horizon;
  eta_ = options_.gain > 0.0 ? options_.gain : servo_.ibvs.gain;
  const DiscreteLinearModel m = [&] {
    const ContinuousLinearModel c = LinearizeAtHover(setup.believed);
    return DiscretizeZoh(c.A_c, c.B_c, setup.control_period_s);
  }();
  A_v_ = m.A, B_v_ = m.B;
  const int rows = (8 + 6 + 4 * n_) * N_;
  LtvQpOptions qo;
  qo.soft_weight = options_.fov_weight;
  qo.max_iterations = options_.max_iterations;
  qo.max_working_set = std::min(kNu * N_, 96);
  qo.driven_states = kNx;  // the inputs drive the vehicle; the features do not feed back (FillStages)
  qo.undriven_block = 2;   // a point's rate depends on its own coordinates only: I + h J_s is 2 x 2 block diagonal
  qp_ = std::make_unique<LtvQp>(nz_, N_, rows, qo);
  goal_ = setup.goal;
  heading_rad_ = setup.goal_yaw_rad;
  IbvsOptions ibvs = servo_.ibvs;
  ibvs.gain = eta_, ibvs.adaptive_gain = false, ibvs.min_features = std::min(ibvs.min_features, n_);
  ibvs.max_features = std::max(ibvs.max_features, n_);
  Result<std::unique_ptr<IbvsLaw>> law = IbvsLaw::Create(ibvs);
  if (!law) return law.error();
  ibvs_ = std::move(law).value();
  measured_.assign(n_, FeatureMeasurement{});
  v_star_.assign(N_ + 1, Eigen::Vector3d::Zero());
  s0_ = LtvVector::Zero(2 * n_), depth0_ = LtvVector::Ones(n_);
  x_bar_.assign(N_ + 1, State::Zero());
  s_bar_.assign(N_ + 1, s0_), depth_bar_.assign(N_ + 1, depth0_), s_dot_bar_.assign(N_ + 1, s0_);
  J_x_.assign(N_ + 1, LtvMatrix::Zero(2 * n_, kNx));
  J_s_.assign(N_ + 1, LtvMatrix::Zero(2 * n_, 2 * n_));
  plan_u_.assign(N_, Input::Zero());
  plan_z_.assign(N_ + 1, LtvVector::Zero(nz_));
  has_plan_ = false;
  BuildRows();
  flags_.reserve(qp_->rows().size());
  for (int k = 0; k < N_; ++k) {
    LtvStage& s = qp_->stages()[k];
    s.A.setZero();
    s.A.topLeftCorner<kNx, kNx>() = A_v_;
    s.B.setZero();
    s.B.topRows<kNx>() = B_v_;
    s.R = options_.q_u.asDiagonal();
  }
  command_ = Command{};
  report_ = StepReport{};
  return {};
}

// The rows never change: (8) and the yaw-torque box on u_k, the attitude
// boxes and the image bounds on z_k (px), k = 1..N.
void IbvsLtvMpc::BuildRows() {
  std::vector<LtvRow>& rows = qp_->rows();
  rows.clear();
  const MpcOptions& mpc = servo_.mpc;
  const double mg = setup_.believed.HoverThrustN(), c = mpc.arm_length_m / 4.0;
  const double nu_max = mpc.max_thrust_to_weight * mg;
  for (int k = 0; k < N_; ++k) {  // kInputRowsPerStage rows each
    rows.push_back(InputRow(k, 3, 1.0, 0, 0.0, mg - mpc.min_thrust_n));      // nu >= nu_min
    rows.push_back(InputRow(k, 3, -1.0, 0, 0.0, nu_max - mg));               // nu <= nu_max
    rows.push_back(InputRow(k, 2, 1.0, 0, 0.0, mpc.yaw_torque_limit_nm));
    rows.push_back(InputRow(k, 2, -1.0, 0, 0.0, mpc.yaw_torque_limit_nm));
    for (int axis = 0; axis < 2; ++axis) {                                   // |tau| <= c nu
      rows.push_back(InputRow(k, axis, -1.0, 3, c, c * mg));
      rows.push_back(InputRow(k, axis, 1.0, 3, c, c * mg));
    }
  }
  const PinholeIntrinsics& in = setup_.intrinsics;
  const double m = options_.fov_margin_px;
  state_rows_begin_ = static_cast<int>(rows.size());
  state_rows_per_stage_ = 6 + 4 * n_;
  for (int k = 1; k <= N_; ++k) {
    for (int a = 0; a < 3; ++a) {
      const double limit = a < 2 ? mpc.tilt_limit_rad : mpc.yaw_limit_rad;
      for (double sign : {1.0, -1.0}) {
        rows.push_back(StateRow(k, 3 + a, sign, limit, LtvRowKind::kAttitude));
        rows.back().weight = options_.attitude_weight;  // 0: fov_weight
      }
    }
    for (int i = 0; i < n_; ++i) {
      const int ix = kNx + 2 * i, iy = ix + 1;
      rows.push_back(StateRow(k, ix, in.fx_px, in.cx_px - m, LtvRowKind::kFieldOfView));
      rows.push_back(StateRow(k, ix, -in.fx_px, in.width_px - m - in.cx_px, LtvRowKind::kFieldOfView));
      rows.push_back(StateRow(k, iy, in.fy_px, in.cy_px - m, LtvRowKind::kFieldOfView));
      rows.push_back(StateRow(k, iy, -in.fy_px, in.height_px - m - in.cy_px, LtvRowKind::kFieldOfView));
    }
  }
}

// x0 in the heading frame; s0, Z0 from the frame, missing points from the plan.
void IbvsLtvMpc::ReadState(const Observation& obs) {
  const Eigen::Matrix3d R_HW = Eigen::AngleAxisd(-heading_rad_, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  x0_.head<3>() = R_HW * obs.v_W_mps;
  x0_.segment<3>(3) << obs.rpy_rad(0), obs.rpy_rad(1), WrapAngle(obs.rpy_rad(2) - heading_rad_);
  x0_.tail<3>() = obs.omega_B_radps;
  valid_ = 0;
  for (int i = 0; i < n_ && i < static_cast<int>(obs.features.size()); ++i) {
    const FeatureSample& f = obs.features[i];
    if (f.valid && f.normalized.allFinite() && std::isfinite(f.depth_m) && f.depth_m > 0.0) {
      s0_.segment<2>(2 * i) = f.normalized;
      depth0_[i] = f.depth_m;
      ++valid_;
    } else if (has_plan_) {
      s0_.segment<2>(2 * i) = plan_z_[1].segment(kNx + 2 * i, 2);
      depth0_[i] = depth_bar_[1][i];
    } else {
      s0_.segment<2>(2 * i) = goal_[i].s;
      depth0_[i] = goal_[i].depth_m;
    }
  }
  lost_ = valid_ < std::min(servo_.ibvs.min_features, n_);
}

// Nominal trajectory: the last plan's inputs shifted by `shift` ticks (1: the
// previous tick's plan; 0: this tick's previous iteration), rolled out from
// (x0, s0, Z0); the linearisation of the feature rates at every stage.
void IbvsLtvMpc::RollOutNominal(int shift) {
  const double h = setup_.control_period_s;
  x_bar_[0] = x0_;
  s_bar_[0] = s0_;
  depth_bar_[0] = depth0_;
  for (int k = 0; k <= N_; ++k) {
    for (int i = 0; i < n_; ++i) measured_[i] = {s_bar_[k].segment<2>(2 * i), depth_bar_[k][i], true};
    const IbvsResult& ib = ibvs_->Compute(measured_, goal_);
    v_star_[k].setZero();
    if (ib.ok) v_star_[k] = VelocityReference(ib.v_c, setup_.mount, x_bar_[k].segment<3>(3), servo_.reference).head<3>();
    const CameraTwistLinearization twist = LinearizeCameraTwist(setup_.mount, x_bar_[k]);
    for (int i = 0; i < n_; ++i) {
      const PointLinearization lin = LinearizePoint(twist, s_bar_[k].segment<2>(2 * i), depth_bar_[k][i]);
      s_dot_bar_[k].segment<2>(2 * i) = lin.rate.s_dot;
      J_x_[k].middleRows<2>(2 * i) = lin.J_x;
      J_s_[k].block<2, 2>(2 * i, 2 * i) = lin.J_s;
      if (k < N_) {
        s_bar_[k + 1].segment<2>(2 * i) = s_bar_[k].segment<2>(2 * i) + h * lin.rate.s_dot;
        depth_bar_[k + 1][i] = std::max(kMinDepthM, depth_bar_[k][i] + h * lin.rate.depth_dot);
      }
    }
    if (k < N_) {
      const Input u = has_plan_ ? plan_u_[std::min(k + shift, N_ - 1)] : Input::Zero();
      x_bar_[k + 1] = A_v_ * x_bar_[k] + B_v_ * u;
    }
  }
}

// Stage k's cost (the header's, times factor) from the linearisation at k.
void IbvsLtvMpc::AddStageCost(int k, double factor) {
  LtvStage& st = qp_->stages()[k];
  const int ns = 2 * n_;
  st.Q.setZero();
  st.q.setZero();
  auto Qxx = st.Q.topLeftCorner<kNx, kNx>();
  Qxx.diagonal().segment<3>(3) = factor * options_.q_attitude;
  Qxx.diagonal().segment<3>(6) = factor * options_.q_rate;
  if (lost_) {
    Qxx.diagonal().head<3>().setConstant(factor * options_.hold_velocity_weight);
    return;
  }
  Qxx.diagonal().head<3>() = factor * (options_.q_velocity.array() + options_.track_weight).matrix();
  st.q.head<3>() = -factor * options_.track_weight * v_star_[k];
  LtvVector s_star(ns);
  for (int i = 0; i < n_; ++i) s_star.segment<2>(2 * i) = goal_[i].s;
  const double ws = factor * options_.feature_weight, wd = factor * options_.decay_weight;
  st.Q.block(kNx, kNx, ns, ns).diagonal().array() += ws;
  st.q.segment(kNx, ns) -= ws * s_star;
  // e = C z + d, C = [J_x, J_s + eta I], d = s_dot_bar - J_x x_bar - J_s s_bar - eta s*.
  // C's feature block Cs is 2 x 2 block diagonal (one block per point), so
  // C^T C = [[J_x^T J_x, J_x^T Cs], [Cs^T J_x, Cs^T Cs]] is built block by block.
  const auto Jx = J_x_[k].topLeftCorner(ns, kNx);
  LtvVector d = s_dot_bar_[k] - eta_ * s_star;
  d.noalias() -= Jx.lazyProduct(x_bar_[k]);
  for (int i = 0; i < n_; ++i)
    d.segment<2>(2 * i).noalias() -= J_s_[k].block<2, 2>(2 * i, 2 * i) * s_bar_[k].segment<2>(2 * i);
  st.Q.topLeftCorner<kNx, kNx>().noalias() += wd * Jx.transpose().lazyProduct(Jx);
  st.q.head<kNx>().noalias() += wd * Jx.transpose().lazyProduct(d);
  for (int i = 0; i < n_; ++i) {
    const int j = kNx + 2 * i;
    const Eigen::Matrix2d Cs = J_s_[k].block<2, 2>(2 * i, 2 * i) + eta_ * Eigen::Matrix2d::Identity();
    const Eigen::Matrix<double, kNx, 2> cross = wd * Jx.middleRows<2>(2 * i).transpose() * Cs;
    st.Q.block<kNx, 2>(0, j) += cross;
    st.Q.block<2, kNx>(j, 0) += cross.transpose();
    st.Q.block<2, 2>(j, j).noalias() += wd * Cs.transpose() * Cs;
    st.q.segment<2>(j).noalias() += wd * Cs.transpose() * d.segment<2>(2 * i);
  }
}

// A_k = [[A, 0], [h J_x, I + h J_s]], c_k = s_bar_{k+1} - (I + h J_s) s_bar_k - h J_x x_bar_k.
void IbvsLtvMpc::FillStages() {
  const double h = setup_.control_period_s;
  const int ns = 2 * n_;
  for (int k = 0; k < N_; ++k) {
    LtvStage& st = qp_->stages()[k];
    st.A.block(kNx, 0, ns, kNx) = h * J_x_[k].leftCols<kNx>();
    st.A.block(kNx, kNx, ns, ns) = h * J_s_[k].topLeftCorner(ns, ns);
    st.A.block(kNx, kNx, ns, ns).diagonal().array() += 1.0;
    st.c.head<kNx>().setZero();
    st.c.segment(kNx, ns) = s_bar_[k + 1];
    for (int i = 0; i < n_; ++i)
      st.c.segment<2>(kNx + 2 * i).noalias() -= st.A.block<2, 2>(kNx + 2 * i, kNx + 2 * i) * s_bar_[k].segment<2>(2 * i);
    st.c.segment(kNx, ns).noalias() -= st.A.block(kNx, 0, ns, kNx).lazyProduct(x_bar_[k]);
    AddStageCost(k, k == 0 ? 0.0 : 1.0);
  }
  AddStageCost(N_, options_.terminal_factor);
}

const Command& IbvsLtvMpc::Step(const Observation& obs) {
  const auto start = std::chrono::steady_clock::now();
  if (obs.goal_changed) {
    for (int i = 0; i < n_ && i < static_cast<int>(obs.desired.size()); ++i) goal_[i] = obs.desired[i];
    heading_rad_ = obs.goal_yaw_rad;
    has_plan_ = false;  // the plan was for the old goal and heading
    std::fill(qp_->initial_elastic().begin(), qp_->initial_elastic().end(), 0);
  }
  report_ = StepReport{};
  report_.reports_fov = true;
  ReadState(obs);
  if (!x0_.allFinite() || !s0_.allFinite()) {
    command_.value << 0.0, 0.0, 0.0, setup_.believed.HoverThrustN();
    report_.numerical_error = true;
    report_.numerical_cause = "ibvs_ltv_mpc: a non-finite state estimate or feature";
    has_plan_ = false;
    std::fill(qp_->initial_elastic().begin(), qp_->initial_elastic().end(), 0);
    return command_;
  }
  // Real-time iterations: the first linearises about the previous tick's plan;
  // each further one (options.iterations > 1) about this tick's last solution.
  const LtvSolution* sol = nullptr;
  int qp_iterations = 0;
  for (int it = 0; it < options_.iterations; ++it) {
    RollOutNominal(it == 0 ? 1 : 0);
    FillStages();
    qp_->z0().head<kNx>() = x0_;
    qp_->z0().tail(2 * n_) = s0_;
    sol = &qp_->Solve();
    qp_iterations += sol->iterations;
    if (it + 1 == options_.iterations || sol->status != LtvSolution::Status::kSolved) break;
    for (int k = 0; k < N_; ++k) plan_u_[k] = sol->u[k];
    has_plan_ = true;
    qp_->WarmStartFlags(qp_->initial_elastic());  // this tick's rows: no shift
  }
  Apply(*sol);
  report_.iterations = qp_iterations;
  report_.solve_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
  return command_;
}

// The next tick's QP starts with this solution's elastic rows and working set
// shifted one stage earlier (stage k takes stage k + 1's; the last stage keeps
// its own), as the plan's inputs are: the rows a close pass makes active or
// violates stay so from tick to tick, and each one found again by the active
// set costs iterations.
void IbvsLtvMpc::WarmStart() {
  std::vector<char>& next = qp_->initial_elastic();
  std::fill(next.begin(), next.end(), 0);
  if (!has_plan_ || lost_) return;
  qp_->WarmStartFlags(flags_);
  for (std::size_t r = 0; r < flags_.size(); ++r) {
    if (flags_[r] == 0) continue;
    const int row = static_cast<int>(r);
    const bool state_row = row >= state_rows_begin_;
    const int per_stage = state_row ? state_rows_per_stage_ : kInputRowsPerStage;
    const int first_stage = state_row ? 1 : 0, last_stage = state_row ? N_ : N_ - 1;
    const int stage = first_stage + (state_row ? row - state_rows_begin_ : row) / per_stage;
    if (stage > first_stage) next[static_cast<std::size_t>(row - per_stage)] = flags_[r];
    if (stage == last_stage) next[r] = flags_[r];
  }
}

// u_0 of the solution (clipped to (8) if the solve stopped early), the plan
// for the next tick's nominal, and the report.
void IbvsLtvMpc::Apply(const LtvSolution& sol) {
  const bool solved = sol.status == LtvSolution::Status::kSolved;
  Input u = sol.u[0];
  if (!u.allFinite()) {
    u.setZero();
    report_.numerical_error = true;
    report_.numerical_cause = "ibvs_ltv_mpc: the QP produced a non-finite input";
  }
  const MpcOptions& mpc = servo_.mpc;
  const double mg = setup_.believed.HoverThrustN();
  if (!solved) {
    const double nu = std::clamp(mg + u[3], mpc.min_thrust_n, mpc.max_thrust_to_weight * mg);
    u[3] = nu - mg;
    const double tau_xy = nu * mpc.arm_length_m / 4.0;
    u[0] = std::clamp(u[0], -tau_xy, tau_xy);
    u[1] = std::clamp(u[1], -tau_xy, tau_xy);
    u[2] = std::clamp(u[2], -mpc.yaw_torque_limit_nm, mpc.yaw_torque_limit_nm);
  }
  command_.value = u;
  command_.value[3] += mg;
  has_plan_ = solved && !report_.numerical_error;
  if (has_plan_) {
    for (int k = 0; k < N_; ++k) plan_u_[k] = sol.u[k];
    for (int k = 0; k <= N_; ++k) plan_z_[k] = sol.z[k];
  }
  WarmStart();
  fov_active_rows_ = 0;
  const auto fov = [&](int r) { return qp_->rows()[r].tag == static_cast<int>(LtvRowKind::kFieldOfView); };
  for (int r : sol.active_rows) fov_active_rows_ += fov(r);
  for (int r : sol.elastic_rows) fov_active_rows_ += fov(r);
  report_.fov_active = fov_active_rows_ > 0;
  report_.num_features = valid_;
  report_.features_lost = lost_;
  report_.iterations = sol.iterations;
  report_.solver_status = static_cast<std::uint8_t>(sol.status);
  report_.solved = solved;
  report_.fallback = !solved;
}

}  // namespace servobench::controllers
