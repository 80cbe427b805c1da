// A servobench flight log written as the PX4 ULog a real vehicle would have
// logged for the same flight: the topics and parameters the exporter
// (estimation/ulog_export.h) reads by default, in PX4's frames, with PX4's
// float32 fields. For the ULog route of the identification tests: the same
// flight through `identify FILE.ulg` (export + identify) must give what the
// CSV gives, up to the float32 rounding.
//
//   vehicle_angular_velocity.xyz      omega (FRD)            each CSV row
//   sensor_combined.accelerometer_m_s2 specific force (FRD)  each CSV row
//   vehicle_attitude.q                q (NED <- FRD)          each CSV row
//   vehicle_local_position            p, v (NED)              each CSV row
//   actuator_motors.control[0..3]     rotor_cmd_n / full_scale_n (PX4's normalised thrust)
//   CA_ROTOR_COUNT, CA_ROTOR{i}_PX/PY/PZ/KM  the geometry (FRD; KM = -sigma_i c, > 0 counter-clockwise)
// Timestamps: 1 s + t_s, in whole microseconds. The frame change is the
// exporter's inverse (the same rotation by pi about x: (x, y, z) -> (x, -y, -z),
// quaternion (w, x, y, z) -> (w, x, -y, -z)).
// Needs tests/estimation on the include path (ulog_writer.h).
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

#include <gtest/gtest.h>

#include "servobench/common/rotor_geometry.h"
#include "servobench/estimation/flight_log.h"
#include "ulog_writer.h"

namespace servobench::testing {

// Precondition: the log has the rotor_cmd_n columns with values in
// [0, full_scale_n] (a value outside fails the test: the exporter clamps
// normalised commands to [0, 1]), and `geometry` is a valid kList geometry.
inline std::string Px4UlogOfFlight(const estimation::FlightLog& log, const RotorGeometry& geometry,
                                   double full_scale_n) {
  EXPECT_TRUE(log.columns.rotor_cmd) << "the flight log has no rotor commands";
  UlogWriter w;
  w.Header(0).FlagBits(0, 0);
  DeclarePx4EstimatorFormats(w);
  w.Format("actuator_motors:uint64_t timestamp;float[12] control;");
  w.ParamInt("CA_ROTOR_COUNT", kRotorCount);
  const auto p = RotorPositions(geometry);
  const auto sigma = RotorSpinSigns(geometry);
  for (int i = 0; i < kRotorCount; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const std::string r = "CA_ROTOR" + std::to_string(i) + "_";
    w.ParamFloat(r + "PX", static_cast<float>(p[k].x()));
    w.ParamFloat(r + "PY", static_cast<float>(-p[k].y()));
    w.ParamFloat(r + "PZ", static_cast<float>(-p[k].z()));
    w.ParamFloat(r + "KM", static_cast<float>(-sigma[k] * geometry.yaw_moment_per_thrust_m));
  }
  w.Subscribe(0, 0, "vehicle_angular_velocity").Subscribe(0, 1, "sensor_combined").Subscribe(0, 2, "vehicle_attitude");
  w.Subscribe(0, 3, "vehicle_local_position").Subscribe(0, 4, "actuator_motors");
  auto f = [](double v) { return UlogWriter::Pod(static_cast<float>(v)); };
  auto frd = [&](const Eigen::Vector3d& v) { return f(v.x()) + f(-v.y()) + f(-v.z()); };
  for (const estimation::FlightLogSample& s : log.samples) {
    const std::string t = UlogWriter::Pod(static_cast<std::uint64_t>(std::llround((1.0 + s.t_s) * 1e6)));
    w.Data(0, t + t + frd(s.omega_B_radps));
    w.Data(1, t + frd(s.omega_B_radps) + UlogWriter::Pod(std::uint32_t{0}) + frd(s.specific_force_B_mps2) +
                  std::string(4, '\0'));
    w.Data(2, t + f(s.q_WB.w()) + f(s.q_WB.x()) + f(-s.q_WB.y()) + f(-s.q_WB.z()));
    w.Data(3, t + frd(s.p_W_m) + frd(s.v_W_mps));
    std::string motors = t;
    for (int j = 0; j < 12; ++j) {
      double u = 0.0;
      if (j < kRotorCount) {
        u = s.rotor_cmd_n[j] / full_scale_n;
        EXPECT_TRUE(u >= 0.0 && u <= 1.0) << "t " << s.t_s << " rotor " << j << ": command " << s.rotor_cmd_n[j]
                                          << " N outside [0, " << full_scale_n << "] N";
      }
      motors += f(u);
    }
    w.Data(4, motors);
  }
  return w.bytes();
}

}  // namespace servobench::testing
