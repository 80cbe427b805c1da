#include "servobench/controllers/controller.h"

#include <array>
#include <cctype>

#include "servobench/controllers/ltv_mpc.h"
#include "servobench/controllers/mpc_qp.h"

namespace servobench::controllers {
namespace {

constexpr std::array<std::string_view, 4> kLevelNames = {"wrench", "rotor_thrusts", "attitude_thrust", "velocity"};

constexpr std::array<std::string_view, 4> kWrenchFields = {"tau_x_nm", "tau_y_nm", "tau_z_nm", "thrust_n"};
constexpr std::array<std::string_view, 4> kRotorFields = {"rotor_0_n", "rotor_1_n", "rotor_2_n", "rotor_3_n"};
constexpr std::array<std::string_view, 4> kAttitudeFields = {"roll_rad", "pitch_rad", "yaw_rate_radps", "thrust_n"};
constexpr std::array<std::string_view, 4> kVelocityFields = {"v_x_mps", "v_y_mps", "v_z_mps", "yaw_rate_radps"};

bool IsIdentifier(std::string_view name) {
  if (name.empty() || name.size() > 64 || !std::islower(static_cast<unsigned char>(name.front()))) return false;
  for (const char c : name) {
    if (!(std::islower(static_cast<unsigned char>(c)) || std::isdigit(static_cast<unsigned char>(c)) || c == '_'))
      return false;
  }
  return true;
}

// A built-in visual-servoing controller (visual_servo_controller.h) behind
// the Controller interface: it keeps the goal and heading of the segment and
// reports the QP's diagnostics.
class BuiltinServo final : public Controller {
 public:
  explicit BuiltinServo(std::unique_ptr<VisualServoController> law) : law_(std::move(law)) {}

  Status Reset(const ControllerSetup& setup) override {
    measured_.assign(static_cast<std::size_t>(setup.num_points), {});
    law_->SetGoal(setup.goal);
    law_->SetHeading(setup.goal_yaw_rad);
    return {};
  }

  const Command& Step(const Observation& obs) override {
    if (obs.goal_changed) {
      law_->SetGoal(obs.desired);
      law_->SetHeading(obs.goal_yaw_rad);
    }
    measured_.resize(obs.features.size());
    for (std::size_t i = 0; i < obs.features.size(); ++i) {
      measured_[i].s = obs.features[i].normalized;
      measured_[i].depth_m = obs.features[i].depth_m;
      measured_[i].valid = obs.features[i].valid;
    }
    EstimateInput in;
    in.v_W_mps = obs.v_W_mps;
    in.rpy_rad = obs.rpy_rad;
    in.omega_B_radps = obs.omega_B_radps;
    const ControlOutput& out = law_->Update(measured_, in);
    command_.value = out.wrench;
    report_ = ToStepReport(out);
    return command_;
  }

  [[nodiscard]] const StepReport& report() const override { return report_; }

 private:
  std::unique_ptr<VisualServoController> law_;
  std::vector<FeatureMeasurement> measured_;
  Command command_;  // level wrench
  StepReport report_;
};

ControllerType Builtin(VisualServoType type, std::string summary) {
  ControllerType t;
  t.name = std::string(ToString(type));
  t.summary = std::move(summary);
  t.level = CommandLevel::kWrench;
  t.validate = [name = t.name](const Params& params) -> Status {
    if (params.is_null()) return {};
    return Error("the built-in type " + name +
                 " takes no params; its options are the controller's ibvs, reference, mpc, pid and offset_free "
                 "sections");
  };
  t.create = [type](const ControllerConfig& config) -> Result<std::unique_ptr<Controller>> {
    VisualServoOptions options = config.servo;
    options.type = type;
    Result<std::unique_ptr<VisualServoController>> law = VisualServoController::Create(options);
    if (!law) return law.error();
    return std::unique_ptr<Controller>(std::make_unique<BuiltinServo>(std::move(law).value()));
  };
  return t;
}

}  // namespace

std::string_view ToString(CommandLevel level) { return kLevelNames[static_cast<std::size_t>(level)]; }

std::optional<CommandLevel> ParseCommandLevel(std::string_view name) {
  for (std::size_t i = 0; i < kLevelNames.size(); ++i) {
    if (kLevelNames[i] == name) return static_cast<CommandLevel>(i);
  }
  return std::nullopt;
}

std::span<const std::string_view> CommandFieldNames(CommandLevel level) {
  switch (level) {
    case CommandLevel::kWrench: return kWrenchFields;
    case CommandLevel::kRotorThrusts: return kRotorFields;
    case CommandLevel::kAttitudeThrust: return kAttitudeFields;
    case CommandLevel::kVelocity: break;
  }
  return kVelocityFields;
}

StepReport ToStepReport(const ControlOutput& out) {
  StepReport r;
  r.num_features = out.num_features;
  r.features_lost = out.features_lost;
  r.v_c = out.v_c;
  r.v_ref_W_mps = out.v_ref_W_mps;
  r.solve_us = out.solve_us;
  r.iterations = out.iterations;
  r.solver_status = static_cast<std::uint8_t>(out.primary_status);
  r.solver_infeasible = out.mpc_ran && out.primary_status == MpcSolution::Status::kInfeasible;
  r.solved = out.mpc_solved;
  r.fallback = out.fallback;
  r.numerical_error = out.numerical_error;
  r.numerical_cause = out.numerical_cause;
  return r;
}

const StepReport& Controller::report() const {
  static const StepReport kNone;
  return kNone;
}

std::vector<ControllerType> BuiltinControllerTypes() {
  return {
      Builtin(VisualServoType::kIbvsMpc, "the paper's IBVS-MPC: IBVS (4), reference (18)-(19), the QP (28)"),
      Builtin(VisualServoType::kIbvsMpcOffsetFree,
              "IBVS-MPC with a disturbance observer and offset-free targets (no steady-state error)"),
      Builtin(VisualServoType::kIbvsPid, "IBVS with the cascaded PID baseline (velocity, attitude, rate loops)"),
      LtvMpcControllerType(),
  };
}

ControllerRegistry& ControllerRegistry::Global() {
  static ControllerRegistry* registry = [] {
    auto* r = new ControllerRegistry();
    for (ControllerType& t : BuiltinControllerTypes()) (void)r->Register(std::move(t));
    return r;
  }();
  return *registry;
}

Status ControllerRegistry::Register(ControllerType type) {
  if (!IsIdentifier(type.name))
    return Error("controller type name '" + type.name +
                 "': must be 1-64 characters of [a-z0-9_], starting with a letter");
  if (type.name == kRemoteControllerType)
    return Error("controller type name 'remote' is reserved for controllers driven over the protocol");
  if (!type.create) return Error("controller type " + type.name + ": no create function");
  if (types_.contains(type.name)) return Error("controller type " + type.name + " is already registered");
  const std::string name = type.name;
  types_.emplace(name, std::move(type));
  return {};
}

const ControllerType* ControllerRegistry::Find(std::string_view name) const {
  const auto it = types_.find(name);
  return it == types_.end() ? nullptr : &it->second;
}

std::vector<std::string> ControllerRegistry::Names() const {
  std::vector<std::string> names;
  for (const auto& [name, type] : types_) names.push_back(name);
  return names;
}

}  // namespace servobench::controllers
