#include "servobench/physics/estimator.h"

#include <cassert>
#include <cmath>
#include <sstream>

#include "servobench/physics/attitude.h"

namespace servobench::physics {

Status EstimateNoiseParams::Validate(std::string_view prefix) const {
  const std::pair<const char*, double> fields[] = {
      {"velocity_sigma_mps", velocity_sigma_mps},
      {"attitude_sigma_rad", attitude_sigma_rad},
      {"body_rate_sigma_radps", body_rate_sigma_radps},
      {"specific_force_sigma_mps2", specific_force_sigma_mps2}};
  for (const auto& [name, value] : fields) {
    if (!(value >= 0.0) || !std::isfinite(value)) {
      std::ostringstream os;
      os << prefix << name << ": must be >= 0, got " << value;
      return Error(os.str());
    }
  }
  return {};
}

StateEstimator::StateEstimator(const EstimateNoiseParams& noise, std::uint64_t seed) : noise_(noise), rng_(seed) {
  assert(noise.Validate().ok());
  noise_free_ = noise.velocity_sigma_mps == 0.0 && noise.attitude_sigma_rad == 0.0 &&
                noise.body_rate_sigma_radps == 0.0 && noise.specific_force_sigma_mps2 == 0.0;
}

Eigen::Vector3d StateEstimator::Draw(double sigma) {
  // Always draw, so the stream of one field does not depend on the others' sigmas.
  const double a = unit_normal_(rng_);
  const double b = unit_normal_(rng_);
  const double c = unit_normal_(rng_);
  return sigma * Eigen::Vector3d(a, b, c);
}

StateEstimate StateEstimator::Estimate(const VehicleState& truth, const ImuSample& imu) {
  StateEstimate e;
  if (noise_free_) {
    // No noise at all: no draws either (nothing random can depend on them).
    e.v_W_mps = truth.v_W_mps;
    e.q_WB = truth.q_WB.normalized();
    e.euler_rpy_rad = EulerZyxFromQuaternion(e.q_WB);
    e.omega_B_radps = truth.omega_B_radps;
    e.specific_force_B_mps2 = imu.specific_force_B_mps2;
    return e;
  }
  e.v_W_mps = truth.v_W_mps + Draw(noise_.velocity_sigma_mps);
  e.q_WB = (truth.q_WB * QuaternionFromRotationVector(Draw(noise_.attitude_sigma_rad))).normalized();
  e.euler_rpy_rad = EulerZyxFromQuaternion(e.q_WB);
  e.omega_B_radps = truth.omega_B_radps + Draw(noise_.body_rate_sigma_radps);
  e.specific_force_B_mps2 = imu.specific_force_B_mps2 + Draw(noise_.specific_force_sigma_mps2);
  return e;
}

}  // namespace servobench::physics
