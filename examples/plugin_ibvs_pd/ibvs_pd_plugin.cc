// The servobench plugin of the example controller type `ibvs_pd`
// (README.md beside this file): the law of ibvs_pd_law.h behind the
// Controller interface, with its params read and checked by a ParamReader.
//
//   controller:
//     type: ibvs_pd
//     params: {gain: 0.5, kv: 2, kp_att: [100, 100, 16], kd_att: [16, 16, 8],
//              max_tilt_deg: 20, max_speed_mps: 1}
#include <algorithm>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "ibvs_pd_law.h"
#include "servobench/controllers/plugin.h"

namespace {

namespace ctl = servobench::controllers;
using servobench::Error;
using servobench::Result;
using servobench::Status;

// `params` into `gains` (absent keys keep their defaults); errors name the
// field relative to params ("gain: must be > 0, got -1").
Status ReadGains(const ctl::Params& params, ibvs_pd::Gains& gains) {
  ctl::ParamReader r(params, {"gain", "kv", "kp_att", "kd_att", "max_tilt_deg", "max_speed_mps"});
  if (r.Number("gain", gains.gain)) r.Positive("gain", gains.gain);
  if (r.Number("kv", gains.kv)) r.Positive("kv", gains.kv);
  Eigen::Vector3d kp(gains.kp_att[0], gains.kp_att[1], gains.kp_att[2]);
  if (r.Vector<3>("kp_att", kp)) {
    for (int i = 0; i < 3; ++i) r.Positive("kp_att[" + std::to_string(i) + "]", kp[i]);
  }
  Eigen::Vector3d kd(gains.kd_att[0], gains.kd_att[1], gains.kd_att[2]);
  if (r.Vector<3>("kd_att", kd)) {
    for (int i = 0; i < 3; ++i) r.NonNegative("kd_att[" + std::to_string(i) + "]", kd[i]);
  }
  double max_tilt_deg = 20.0;
  if (r.Number("max_tilt_deg", max_tilt_deg)) r.InRange("max_tilt_deg", max_tilt_deg, 1.0, 60.0);
  if (r.Number("max_speed_mps", gains.max_speed_mps)) r.Positive("max_speed_mps", gains.max_speed_mps);
  for (int i = 0; i < 3; ++i) {
    gains.kp_att[i] = kp[i];
    gains.kd_att[i] = kd[i];
  }
  gains.max_tilt_rad = max_tilt_deg * ibvs_pd::kDegToRad;
  return r.status();
}

class IbvsPd final : public ctl::Controller {
 public:
  explicit IbvsPd(const ibvs_pd::Gains& gains) : gains_(gains) {}

  Status Reset(const ctl::ControllerSetup& setup) override {
    vehicle_.mass_kg = setup.believed.mass_kg;
    vehicle_.gravity_mps2 = setup.believed.gravity_mps2;
    for (int i = 0; i < 3; ++i) {
      vehicle_.inertia_kgm2[i] = setup.believed.inertia_kgm2[i];
      for (int j = 0; j < 3; ++j) vehicle_.R_BC[i][j] = setup.mount.R_BC(i, j);
    }
    points_.assign(static_cast<std::size_t>(setup.num_points), {});
    return {};
  }

  const ctl::Command& Step(const ctl::Observation& o) override {
    const std::size_t n = std::min(o.features.size(), o.desired.size());
    points_.resize(n);  // the same size every tick: no allocation after Reset
    for (std::size_t i = 0; i < n; ++i) {
      const ctl::FeatureSample& f = o.features[i];
      ibvs_pd::Point& p = points_[i];
      p.x = f.normalized.x();
      p.y = f.normalized.y();
      p.depth_m = f.depth_m;
      p.x_goal = o.desired[i].s.x();
      p.y_goal = o.desired[i].s.y();
      p.valid = f.valid;
    }
    ibvs_pd::State s;
    for (int i = 0; i < 3; ++i) {
      s.v_W_mps[i] = o.v_W_mps[i];
      s.rpy_rad[i] = o.rpy_rad[i];
      s.omega_B_radps[i] = o.omega_B_radps[i];
    }
    s.q_WB[0] = o.q_WB.w();
    s.q_WB[1] = o.q_WB.x();
    s.q_WB[2] = o.q_WB.y();
    s.q_WB[3] = o.q_WB.z();
    s.goal_yaw_rad = o.goal_yaw_rad;
    ibvs_pd::Step(gains_, vehicle_, points_.data(), static_cast<int>(n), s, out_);

    command_.value = Eigen::Vector4d(out_.wrench[0], out_.wrench[1], out_.wrench[2], out_.wrench[3]);
    report_.num_features = out_.num_used;
    report_.features_lost = !out_.servoing;
    for (int i = 0; i < 6; ++i) report_.v_c[i] = out_.v_c[i];
    report_.v_ref_W_mps = Eigen::Vector3d(out_.v_ref_W_mps[0], out_.v_ref_W_mps[1], out_.v_ref_W_mps[2]);
    return command_;
  }

  [[nodiscard]] const ctl::StepReport& report() const override { return report_; }

 private:
  ibvs_pd::Gains gains_;
  ibvs_pd::Vehicle vehicle_;
  std::vector<ibvs_pd::Point> points_;
  ibvs_pd::Output out_;
  ctl::Command command_;  // level wrench
  ctl::StepReport report_;
};

Status RegisterIbvsPd(ctl::ControllerRegistry& registry) {
  ctl::ControllerType type;
  type.name = "ibvs_pd";
  type.summary = "example plugin: IBVS velocity law, P velocity loop, PD attitude (no MPC); examples/plugin_ibvs_pd";
  type.level = ctl::CommandLevel::kWrench;
  type.validate = [](const ctl::Params& params) -> Status {
    ibvs_pd::Gains unused;
    return ReadGains(params, unused);
  };
  type.create = [](const ctl::ControllerConfig& config) -> Result<std::unique_ptr<ctl::Controller>> {
    ibvs_pd::Gains gains;
    if (const Status read = ReadGains(config.params, gains); !read) return read.error();
    return std::unique_ptr<ctl::Controller>(std::make_unique<IbvsPd>(gains));
  };
  return registry.Register(std::move(type));
}

}  // namespace

SERVOBENCH_PLUGIN(RegisterIbvsPd);
