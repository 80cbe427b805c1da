// ULog -> flight log (estimation/ulog_export.h): a synthetic PX4 log of
// known analytic signals checks the frame conversions (NED/FRD -> NWU/FLU),
// the resampling (linear, slerp, hold) and its interval, the PWM mapping and
// the motor order; the two shipped real logs must export with sane values.
#include "result_value.h"
#include "servobench/estimation/ulog_export.h"

#include <cmath>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "ulog_writer.h"
#include "test_paths.h"

using servobench::testing::IsOk;
using servobench::testing::ErrorText;

namespace servobench::estimation {
namespace {

using testing::UlogWriter;
const std::filesystem::path kDataDir = servobench::testing::SourceDir() / "tests" / "data" / "px4-ulog";

std::span<const std::uint8_t> Bytes(const std::string& s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}
std::string F(float v) { return UlogWriter::Pod(v); }
std::string T(double t_s) { return UlogWriter::Pod(static_cast<std::uint64_t>(std::llround(t_s * 1e6))); }
double Yaw(double t) { return 0.5 * (t - 1.0); }  // NED yaw, rad

// PX4-like topics with analytic values:
//   angular velocity (FRD)  (1 + t, 2, 3)         100 Hz on [1.0, 2.0] s
//   accelerometer (FRD)     (0.1, 0.2, -9.81)     200 Hz on [0.9, 2.1] s
//   attitude (NED/FRD)      yaw 0.5 (t - 1)        50 Hz on [1.0, 2.2] s
//   local position velocity (t, 1, -2) (NED)       10 Hz on [1.05, 2.25] s
//   actuator outputs (PWM)  1000 + 100 (j + 1) + k (k-th sample), 20 Hz on [1.0, 2.2] s
std::string SyntheticLog(bool gap = false, bool motors_normalized = false) {
  UlogWriter w;
  w.Header(0).FlagBits(0, 0);
  DeclarePx4EstimatorFormats(w);
  w.Format("actuator_outputs:uint64_t timestamp;uint32_t noutputs;float[16] output;");
  w.Format("actuator_motors:uint64_t timestamp;float[12] control;");
  w.ParamInt("PWM_MAIN_MIN", 1000);
  w.ParamInt("PWM_MAIN_MAX", 2000);
  w.Subscribe(0, 0, "vehicle_angular_velocity").Subscribe(0, 1, "sensor_combined").Subscribe(0, 2, "vehicle_attitude");
  w.Subscribe(0, 3, "vehicle_local_position").Subscribe(0, 4, motors_normalized ? "actuator_motors" : "actuator_outputs");
  for (int i = 0; i <= 250; ++i) {  // 0.9 .. 2.25 s in 1 / 200 s steps
    const double t = 0.9 + i * 0.005;
    auto on_grid = [&](double start, double end, double rate) {
      const double k = (t - start) * rate;
      return t >= start - 1e-9 && t <= end + 1e-9 && std::abs(k - std::round(k)) < 1e-6;
    };
    if (on_grid(1.0, 2.0, 100) && !(gap && t > 1.3 && t < 1.6)) {
      w.Data(0, T(t) + T(t) + F(static_cast<float>(1 + t)) + F(2) + F(3));
    }
    if (on_grid(0.9, 2.1, 200)) w.Data(1, T(t) + F(0) + F(0) + F(0) + UlogWriter::Pod(0u) + F(0.1f) + F(0.2f) + F(-9.81f));
    if (on_grid(1.0, 2.2, 50)) {
      const double y = Yaw(t);
      w.Data(2, T(t) + F(static_cast<float>(std::cos(y / 2))) + F(0) + F(0) + F(static_cast<float>(std::sin(y / 2))));
    }
    if (on_grid(1.05, 2.25, 10)) w.Data(3, T(t) + F(0) + F(0) + F(0) + F(static_cast<float>(t)) + F(1) + F(-2));
    if (on_grid(1.0, 2.2, 20)) {
      const int k = static_cast<int>(std::lround((t - 1.0) * 20));
      std::string d = T(t);
      if (motors_normalized) {
        for (int j = 0; j < 12; ++j) d += F(j == 1 ? std::nanf("") : 0.1f * static_cast<float>(j + 1));
      } else {
        d += UlogWriter::Pod(4u);
        for (int j = 0; j < 16; ++j) d += F(static_cast<float>(1000 + 100 * (j + 1) + k));
      }
      w.Data(4, d);
    }
  }
  return w.bytes();
}

// The frames of docs/architecture.md (world z up, body FLU) from PX4's NED/FRD, and the
// resampling rules of the header, checked against the analytic signals.
TEST(UlogExport, ConvertsFramesAndResamplesAnalyticSignals) {
  const std::string log = SyntheticLog();
  UlogExportReport report;
  const auto out = ExportUlog(Bytes(log), UlogExportMapping{}, &report);
  ASSERT_TRUE(out) << out.error().message;
  // Interval: latest start 1.05 s (local position), earliest end 2.0 s (angular velocity).
  EXPECT_NEAR(report.t0_log_s, 1.05, 1e-9);
  EXPECT_NEAR(report.t1_log_s, 2.0, 1e-9);
  ASSERT_EQ(out->samples.size(), 96u);
  EXPECT_TRUE(out->columns.velocity && out->columns.position && out->columns.motor_u);
  EXPECT_FALSE(out->columns.wrench_cmd);
  EXPECT_EQ(report.motors, "actuator_outputs[0].{output[0],output[1],output[2],output[3]}");
  for (std::size_t k = 0; k < out->samples.size(); ++k) {
    const FlightLogSample& s = out->samples[k];
    const double t = 1.05 + s.t_s;
    EXPECT_NEAR(s.t_s, 0.01 * static_cast<double>(k), 1e-9);
    EXPECT_NEAR(s.omega_B_radps.x(), 1 + t, 2e-6);
    EXPECT_NEAR(s.omega_B_radps.y(), -2, 1e-6);
    EXPECT_NEAR(s.omega_B_radps.z(), -3, 1e-6);
    EXPECT_NEAR(s.specific_force_B_mps2.x(), 0.1, 1e-6);
    EXPECT_NEAR(s.specific_force_B_mps2.y(), -0.2, 1e-6);
    EXPECT_NEAR(s.specific_force_B_mps2.z(), 9.81, 1e-5);
    // Yaw psi in NED is -psi about the NWU z axis; slerp of two yaw rotations is linear in yaw.
    EXPECT_NEAR(s.q_WB.w(), std::cos(Yaw(t) / 2), 1e-6);
    EXPECT_NEAR(s.q_WB.z(), -std::sin(Yaw(t) / 2), 1e-6);
    EXPECT_NEAR(s.q_WB.norm(), 1.0, 1e-12);
    EXPECT_NEAR(s.v_W_mps.x(), t, 1e-5);
    EXPECT_NEAR(s.v_W_mps.y(), -1, 1e-6);
    EXPECT_NEAR(s.v_W_mps.z(), 2, 1e-6);  // climbing
    // Hold: the newest 20 Hz PWM sample at or before t, mapped with PWM_MAIN_MIN/MAX.
    const int held = static_cast<int>(std::floor((t - 1.0) * 20 + 1e-6));
    for (int r = 0; r < 4; ++r) EXPECT_NEAR(s.motor_u[r], (100.0 * (r + 1) + held) / 1000.0, 1e-6) << k;
  }
}

TEST(UlogExport, MotorOrderAndNormalizedMotors) {
  UlogExportMapping m;
  m.motor_order = {3, 2, 1, 0};
  const auto out = ExportUlog(Bytes(SyntheticLog(false, true)), m);
  ASSERT_TRUE(out) << out.error().message;
  const FlightLogSample& s = out->samples.front();
  // actuator_motors control[j] = 0.1 (j + 1), control[1] NaN (disarmed) -> 0; rotor i <- motor order[i].
  EXPECT_NEAR(s.motor_u[0], 0.4, 1e-6);
  EXPECT_NEAR(s.motor_u[1], 0.3, 1e-6);
  EXPECT_EQ(s.motor_u[2], 0.0);
  EXPECT_NEAR(s.motor_u[3], 0.1, 1e-6);
}

TEST(UlogExport, DropsTicksInsideDataGaps) {
  UlogExportMapping m;
  m.max_gap_s = 0.05;
  UlogExportReport report;
  const auto out = ExportUlog(Bytes(SyntheticLog(true)), m, &report);
  ASSERT_TRUE(out) << out.error().message;
  EXPECT_GT(report.dropped_gap, 25u);
  EXPECT_EQ(out->samples.size() + report.dropped_gap, 96u);
  for (std::size_t i = 1; i < out->samples.size(); ++i) EXPECT_GT(out->samples[i].t_s, out->samples[i - 1].t_s);
  for (const FlightLogSample& s : out->samples) EXPECT_FALSE(s.t_s > 0.25 && s.t_s < 0.549) << s.t_s;
}

TEST(UlogExport, WrenchOnlyWithUnits) {
  UlogWriter w;
  w.Header(0);
  w.Format("vehicle_angular_velocity:uint64_t timestamp;float[3] xyz;");
  w.Format("vehicle_acceleration:uint64_t timestamp;float[3] xyz;");
  w.Format("vehicle_attitude:uint64_t timestamp;float[4] q;");
  w.Format("vehicle_thrust_setpoint:uint64_t timestamp;float[3] xyz;");
  w.Format("vehicle_torque_setpoint:uint64_t timestamp;float[3] xyz;");
  const char* names[] = {"vehicle_angular_velocity", "vehicle_acceleration", "vehicle_attitude",
                         "vehicle_thrust_setpoint", "vehicle_torque_setpoint"};
  for (std::uint16_t i = 0; i < 5; ++i) w.Subscribe(0, i, names[i]);
  for (int k = 0; k <= 10; ++k) {
    const double t = 1.0 + 0.1 * k;
    w.Data(0, T(t) + F(0) + F(0) + F(0)).Data(1, T(t) + F(0) + F(0) + F(-9.8f));
    w.Data(2, T(t) + F(1) + F(0) + F(0) + F(0));
    w.Data(3, T(t) + F(0) + F(0) + F(-0.5f)).Data(4, T(t) + F(0.1f) + F(0.2f) + F(0.3f));
  }
  const auto unscaled = ExportUlog(Bytes(w.bytes()), UlogExportMapping{});
  ASSERT_FALSE(unscaled);
  EXPECT_NE(unscaled.error().message.find("thrust_n_per_unit"), std::string::npos) << unscaled.error().message;
  UlogExportMapping m;
  m.thrust_n_per_unit = 40;
  m.torque_nm_per_unit = {2, 2, 1};
  const auto out = ExportUlog(Bytes(w.bytes()), m);
  ASSERT_TRUE(out) << out.error().message;
  EXPECT_TRUE(out->columns.wrench_cmd);
  EXPECT_FALSE(out->columns.motor_u);
  EXPECT_NEAR(out->samples[3].thrust_cmd_n, 20.0, 1e-5);  // -(-0.5) * 40, up
  EXPECT_NEAR(out->samples[3].tau_cmd_nm.x(), 0.2, 1e-6);
  EXPECT_NEAR(out->samples[3].tau_cmd_nm.y(), -0.4, 1e-6);
  EXPECT_NEAR(out->samples[3].tau_cmd_nm.z(), -0.3, 1e-6);
}

// Samples logged out of time order (PX4 writes topics from several threads)
// are put back in order before resampling.
TEST(UlogExport, SortsSamplesLoggedOutOfOrder) {
  UlogWriter w;
  w.Header(0);
  w.Format("vehicle_angular_velocity:uint64_t timestamp;float[3] xyz;");
  w.Format("vehicle_acceleration:uint64_t timestamp;float[3] xyz;");
  w.Format("vehicle_attitude:uint64_t timestamp;float[4] q;");
  w.Format("actuator_motors:uint64_t timestamp;float[12] control;");
  const char* names[] = {"vehicle_angular_velocity", "vehicle_acceleration", "vehicle_attitude", "actuator_motors"};
  for (std::uint16_t i = 0; i < 4; ++i) w.Subscribe(0, i, names[i]);
  for (int k = 10; k >= 0; --k) {  // newest first
    const double t = 1.0 + 0.1 * k;
    w.Data(0, T(t) + F(static_cast<float>(t)) + F(0) + F(0)).Data(1, T(t) + F(0) + F(0) + F(-9.8f));
    const double y = Yaw(t);
    w.Data(2, T(t) + F(static_cast<float>(std::cos(y / 2))) + F(0) + F(0) + F(static_cast<float>(std::sin(y / 2))));
    std::string m = T(t);
    for (int j = 0; j < 12; ++j) m += F(static_cast<float>(0.05 * k));
    w.Data(3, m);
  }
  const auto out = ExportUlog(Bytes(w.bytes()), UlogExportMapping{});
  ASSERT_TRUE(out) << out.error().message;
  ASSERT_EQ(out->samples.size(), 101u);
  for (const FlightLogSample& s : out->samples) {
    const double t = 1.0 + s.t_s;
    EXPECT_NEAR(s.omega_B_radps.x(), t, 1e-6);
    EXPECT_NEAR(s.q_WB.z(), -std::sin(Yaw(t) / 2), 1e-6);
    EXPECT_NEAR(s.motor_u[0], 0.05 * std::floor(s.t_s * 10 + 1e-6), 1e-6);
  }
}

TEST(UlogExport, MissingSignalNamesTheCandidates) {
  UlogWriter w;
  w.Header(0).Format("vehicle_attitude:uint64_t timestamp;float[4] quat;").Subscribe(0, 1, "vehicle_attitude");
  w.Data(1, T(1) + F(1) + F(0) + F(0) + F(0)).Data(1, T(2) + F(1) + F(0) + F(0) + F(0));
  const auto missing = ExportUlog(Bytes(w.bytes()), UlogExportMapping{});
  ASSERT_FALSE(missing);
  const std::string& error = missing.error().message;
  EXPECT_NE(error.find("no angular_velocity in the log"), std::string::npos) << error;
  EXPECT_NE(error.find("vehicle_angular_velocity[0].{xyz[0],xyz[1],xyz[2]}: not in the log"), std::string::npos)
      << error;
  UlogExportMapping m;
  m.angular_velocity = {{"vehicle_attitude", 0, {"quat[0]", "quat[1]", "quat[2]"}, {}}};
  m.specific_force = m.angular_velocity;
  const auto no_field = ExportUlog(Bytes(w.bytes()), m);
  ASSERT_FALSE(no_field);
  EXPECT_NE(no_field.error().message.find("topic 'vehicle_attitude' has no field 'q[0]'"), std::string::npos)
      << no_field.error().message;
}

TEST(UlogExport, ValidateNamesTheField) {
  UlogExportMapping m;
  m.motor_order = {0, 1, 1, 2};
  EXPECT_NE(ErrorText(m.Validate(), "").find("motor_order"), std::string::npos);
  m = {};
  m.attitude[0].fields.pop_back();
  EXPECT_NE(ErrorText(m.Validate(), "").find("attitude[0].fields: needs 4 field(s), got 3"), std::string::npos);
  m = {};
  m.rate_hz = 0;
  EXPECT_NE(ErrorText(m.Validate(), "").find("rate_hz"), std::string::npos);
  m = {};
  m.angular_velocity.clear();
  EXPECT_NE(ErrorText(m.Validate(), "").find("angular_velocity: needs at least one topic"), std::string::npos);
  EXPECT_TRUE(IsOk(UlogExportMapping{}.Validate()));
}

// Both shipped real logs export: increasing time, unit quaternions, about 1 g
// of specific force along body z up (on the ground and in hover), motor
// commands in [0, 1].
TEST(UlogExport, ShippedLogsExportWithSaneMagnitudes) {
  for (const char* name : {"sample_log_small", "sample_px4_events"}) {
    SCOPED_TRACE(name);
    UlogExportReport report;
    const auto out = ExportUlog(kDataDir / (std::string(name) + ".ulg"), UlogExportMapping{}, &report);
    ASSERT_TRUE(out) << out.error().message;
    ASSERT_GT(out->samples.size(), 500u);
    EXPECT_TRUE(out->columns.motor_u);
    double fz = 0;
    for (std::size_t i = 0; i < out->samples.size(); ++i) {
      const FlightLogSample& s = out->samples[i];
      if (i > 0) {
        EXPECT_GT(s.t_s, out->samples[i - 1].t_s);
      }
      EXPECT_NEAR(s.q_WB.norm(), 1.0, 1e-9);
      EXPECT_LT(s.omega_B_radps.norm(), 10.0);
      EXPECT_NEAR(s.specific_force_B_mps2.norm(), 9.81, 3.0);
      for (int r = 0; r < 4; ++r) EXPECT_TRUE(s.motor_u[r] >= 0 && s.motor_u[r] <= 1);
      fz += s.specific_force_B_mps2.z();
    }
    EXPECT_NEAR(fz / static_cast<double>(out->samples.size()), 9.81, 0.4);
  }
}

// vehicle_land_detected becomes the on_ground column, held from each change:
// the SITL flight of sample_px4_events is on the ground until the detector's
// take-off at 16.77 s and again from its landing at 27.36 s.
TEST(UlogExport, LandDetectedBecomesTheOnGroundColumn) {
  UlogExportReport report;
  const auto out = ExportUlog(kDataDir / "sample_px4_events.ulg", UlogExportMapping{}, &report);
  ASSERT_TRUE(out) << out.error().message;
  ASSERT_TRUE(out->columns.on_ground);
  EXPECT_EQ(report.land_detected, "vehicle_land_detected[0].{landed,ground_contact,maybe_landed}");
  int changes = 0;
  for (std::size_t i = 0; i < out->samples.size(); ++i) {
    const FlightLogSample& s = out->samples[i];
    ASSERT_TRUE(s.on_ground == 0.0 || s.on_ground == 1.0) << i;
    if (i > 0 && s.on_ground != out->samples[i - 1].on_ground) ++changes;
    if (s.t_s < 16.7 || s.t_s > 27.4) {
      EXPECT_EQ(s.on_ground, 1.0) << s.t_s;
    }
    if (s.t_s > 16.8 && s.t_s < 27.3) {
      EXPECT_EQ(s.on_ground, 0.0) << s.t_s;
    }
  }
  EXPECT_EQ(changes, 2);
  // Written and read back with the CSV.
  const auto read = ParseFlightLogCsv(FormatFlightLogCsv(*out));
  ASSERT_TRUE(read.log) << read.error;
  EXPECT_TRUE(read.log->columns.on_ground);
  EXPECT_EQ(read.log->samples[2000].on_ground, out->samples[2000].on_ground);
}

}  // namespace
}  // namespace servobench::estimation

namespace servobench::estimation {
namespace {

// PX4's CA_ROTOR* parameters -> servobench's geometry: FRD -> FLU, spin from
// the sign of KM, the rotor order through motor_order; the refusals name why.
TEST(UlogGeometry, ControlAllocationParametersBecomeARotorList) {
  std::map<std::string, double> p = {{"CA_ROTOR_COUNT", 4}};
  const double px[4] = {0.15, -0.15, 0.15, -0.15}, py[4] = {0.25, -0.19, -0.25, 0.19}, km[4] = {0.05, 0.05, -0.05, -0.05};
  for (int i = 0; i < 4; ++i) {
    const std::string r = "CA_ROTOR" + std::to_string(i) + "_";
    p[r + "PX"] = px[i];
    p[r + "PY"] = py[i];
    p[r + "PZ"] = -0.02;
    p[r + "KM"] = km[i];
  }
  const Px4Geometry g = GeometryFromPx4Parameters(p);
  ASSERT_TRUE(g.geometry) << g.note;
  EXPECT_EQ(g.geometry->layout, RotorLayout::kList);
  EXPECT_EQ(g.geometry->positions_m[0], Eigen::Vector3d(0.15, -0.25, 0.02));  // front-right in FLU
  EXPECT_EQ(g.geometry->spin[0], -1.0);                                      // KM > 0: counter-clockwise
  EXPECT_EQ(g.geometry->spin[2], 1.0);
  EXPECT_DOUBLE_EQ(g.geometry->yaw_moment_per_thrust_m, 0.05);
  const Px4Geometry swapped = GeometryFromPx4Parameters(p, {1, 0, 2, 3});
  ASSERT_TRUE(swapped.geometry);
  EXPECT_EQ(swapped.geometry->positions_m[0], Eigen::Vector3d(-0.15, 0.19, 0.02));

  auto refused = [&](std::map<std::string, double> q) { return GeometryFromPx4Parameters(q).note; };
  EXPECT_NE(refused({}).find("no CA_ROTOR_COUNT"), std::string::npos);
  auto hexa = p;
  hexa["CA_ROTOR_COUNT"] = 6;
  EXPECT_NE(refused(hexa).find("CA_ROTOR_COUNT = 6"), std::string::npos);
  auto no_spin = p;
  no_spin["CA_ROTOR1_KM"] = 0;
  EXPECT_EQ(refused(no_spin), "CA_ROTOR1_KM = 0: no spin direction");
  auto coincident = p;
  coincident["CA_ROTOR3_PX"] = 0.15;
  coincident["CA_ROTOR3_PY"] = -0.25;
  EXPECT_NE(refused(coincident).find("coincident"), std::string::npos) << refused(coincident);
}

// Unequal |KM| (propellers that differ) stay per rotor, in motor order: the
// simulator and the fit's yaw weights use each rotor's own c_i, and the
// common c (the fit's prior) is their mean. Equal |KM| give the common c
// alone, so the geometry files of today's logs do not change.
TEST(UlogGeometry, UnequalKmStayPerRotorInMotorOrder) {
  std::map<std::string, double> p = {{"CA_ROTOR_COUNT", 4}};
  const double px[4] = {0.15, -0.15, 0.15, -0.15}, py[4] = {0.25, -0.19, -0.25, 0.19},
               km[4] = {0.05, 0.06, -0.045, -0.05};
  for (int i = 0; i < 4; ++i) {
    const std::string r = "CA_ROTOR" + std::to_string(i) + "_";
    p[r + "PX"] = px[i];
    p[r + "PY"] = py[i];
    p[r + "KM"] = km[i];
  }
  const Px4Geometry g = GeometryFromPx4Parameters(p);
  ASSERT_TRUE(g.geometry) << g.note;
  for (std::size_t i = 0; i < 4; ++i) {
    ASSERT_TRUE(g.geometry->rotor_yaw_moment_per_thrust_m[i]) << i;
    EXPECT_DOUBLE_EQ(*g.geometry->rotor_yaw_moment_per_thrust_m[i], std::abs(km[i]));
  }
  EXPECT_DOUBLE_EQ(g.geometry->yaw_moment_per_thrust_m, (0.05 + 0.06 + 0.045 + 0.05) / 4.0);
  EXPECT_NE(g.note.find("kept per rotor"), std::string::npos) << g.note;
  const Eigen::Matrix4d A = Allocation(*g.geometry);
  for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(std::abs(A(2, i)), std::abs(km[i]));
  const Px4Geometry swapped = GeometryFromPx4Parameters(p, {1, 0, 2, 3});
  ASSERT_TRUE(swapped.geometry);
  EXPECT_DOUBLE_EQ(*swapped.geometry->rotor_yaw_moment_per_thrust_m[0], 0.06);
  for (int i = 0; i < 4; ++i) p["CA_ROTOR" + std::to_string(i) + "_KM"] = i < 2 ? 0.05 : -0.05;
  const Px4Geometry equal = GeometryFromPx4Parameters(p);
  ASSERT_TRUE(equal.geometry);
  for (const auto& c : equal.geometry->rotor_yaw_moment_per_thrust_m) EXPECT_FALSE(c);
}

// The shipped SITL log carries the Iris geometry; the export reports it.
TEST(UlogGeometry, ShippedSitlLogHasTheIrisGeometry) {
  UlogExportReport report;
  ASSERT_TRUE(ExportUlog(kDataDir / "sample_px4_events.ulg", UlogExportMapping{}, &report));
  ASSERT_TRUE(report.geometry) << report.geometry_note;
  EXPECT_NEAR(report.geometry->positions_m[1].y(), 0.1875, 1e-7);  // rear-left, shorter arm
  EXPECT_NEAR(report.geometry->positions_m[0].y(), -0.245, 1e-7);
  UlogExportReport old;
  ASSERT_TRUE(ExportUlog(kDataDir / "sample_log_small.ulg", UlogExportMapping{}, &old));
  EXPECT_FALSE(old.geometry);
}

}  // namespace
}  // namespace servobench::estimation
