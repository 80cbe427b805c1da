#include "result_value.h"
#include "servobench/estimation/flight_log.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>

#include <unistd.h>

using servobench::testing::IsOk;

namespace servobench::estimation {
namespace {

constexpr const char* kMinimalHeader =
    "t_s,q_w,q_x,q_y,q_z,omega_x_radps,omega_y_radps,omega_z_radps,f_x_mps2,f_y_mps2,f_z_mps2,"
    "rotor0_cmd_n,rotor1_cmd_n,rotor2_cmd_n,rotor3_cmd_n\n";

FlightLog RandomLog(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 3.0);
  FlightLog log;
  log.columns = {true, true, true, true, true, true};
  for (int k = 0; k < n; ++k) {
    FlightLogSample s;
    s.t_s = 0.01 * k + 1e-13 * g(rng);
    s.p_W_m = {g(rng), g(rng), g(rng)};
    s.v_W_mps = {g(rng), g(rng), g(rng)};
    s.q_WB = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    s.omega_B_radps = {g(rng), g(rng), g(rng)};
    s.specific_force_B_mps2 = {g(rng), g(rng), 9.81 + g(rng)};
    s.thrust_cmd_n = 15 + g(rng);
    s.tau_cmd_nm = {g(rng), g(rng), g(rng)};
    s.rotor_cmd_n = {g(rng), g(rng), g(rng), g(rng)};
    s.motor_u = {0.5, 0.25, 1e-300, 0.75};
    s.rotor_thrust_n = {g(rng), kNaN, g(rng), g(rng)};  // nan: a tick without a value
    if (k == 3) s.p_W_m.x() = kNaN;
    log.samples.push_back(s);
  }
  return log;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0 || (std::isnan(a) && std::isnan(b)); }

TEST(FlightLogTest, WriteThenReadIsBitIdentical) {
  const FlightLog log = RandomLog(200, 7);
  const std::string text = FormatFlightLogCsv(log);
  const FlightLogRead r = ParseFlightLogCsv(text, "mem.csv");
  ASSERT_TRUE(r.log) << r.error;
  ASSERT_EQ(r.log->samples.size(), log.samples.size());
  EXPECT_TRUE(r.log->columns.position && r.log->columns.velocity && r.log->columns.wrench_cmd &&
              r.log->columns.rotor_cmd && r.log->columns.motor_u && r.log->columns.rotor_thrust);
  for (std::size_t k = 0; k < log.samples.size(); ++k) {
    const FlightLogSample& a = log.samples[k];
    const FlightLogSample& b = r.log->samples[k];
    EXPECT_TRUE(SameBits(a.t_s, b.t_s));
    for (int i = 0; i < 3; ++i) {
      EXPECT_TRUE(SameBits(a.p_W_m[i], b.p_W_m[i])) << k;
      EXPECT_TRUE(SameBits(a.v_W_mps[i], b.v_W_mps[i]));
      EXPECT_TRUE(SameBits(a.omega_B_radps[i], b.omega_B_radps[i]));
      EXPECT_TRUE(SameBits(a.specific_force_B_mps2[i], b.specific_force_B_mps2[i]));
      EXPECT_TRUE(SameBits(a.tau_cmd_nm[i], b.tau_cmd_nm[i]));
    }
    for (int i = 0; i < 4; ++i) {
      EXPECT_TRUE(SameBits(a.rotor_cmd_n[i], b.rotor_cmd_n[i]));
      EXPECT_TRUE(SameBits(a.motor_u[i], b.motor_u[i]));
      EXPECT_TRUE(SameBits(a.rotor_thrust_n[i], b.rotor_thrust_n[i]));
      // A unit quaternion is re-normalised on read: equal to the last ulp or so.
      EXPECT_NEAR(a.q_WB.coeffs()[i], b.q_WB.coeffs()[i], 4e-16);
    }
    EXPECT_TRUE(SameBits(a.thrust_cmd_n, b.thrust_cmd_n));
  }
  EXPECT_TRUE(std::isnan(r.log->samples[3].p_W_m.x()));
}

TEST(FlightLogTest, WritesOnlyThePresentGroups) {
  FlightLog log = RandomLog(2, 1);
  log.columns = {};
  log.columns.motor_u = true;
  const std::string text = FormatFlightLogCsv(log);
  EXPECT_EQ(text.substr(0, text.find('\n')),
            "t_s,q_w,q_x,q_y,q_z,omega_x_radps,omega_y_radps,omega_z_radps,f_x_mps2,f_y_mps2,f_z_mps2,"
            "motor0_u,motor1_u,motor2_u,motor3_u");
  const FlightLogRead r = ParseFlightLogCsv(text);
  ASSERT_TRUE(r.log) << r.error;
  EXPECT_TRUE(r.log->columns.motor_u);
  EXPECT_FALSE(r.log->columns.rotor_cmd || r.log->columns.position || r.log->columns.rotor_thrust);
  EXPECT_TRUE(std::isnan(r.log->samples[0].p_W_m.x()));  // absent group: nan
}

TEST(FlightLogTest, ColumnsInAnyOrderUnknownOnesIgnoredSpacesAndCrlfTolerated) {
  const std::string text =
      "extra, f_z_mps2,f_y_mps2,f_x_mps2,t_s,q_z,q_y,q_x,q_w,omega_z_radps,omega_y_radps,omega_x_radps,"
      "thrust_cmd_n,tau_x_cmd_nm,tau_y_cmd_nm,tau_z_cmd_nm,comment\r\n"
      "hello, 9.8,0.2,0.1,0.5,0,0,0,2,3,2,1,17,0.01,0.02,0.03,abc\r\n"
      "\r\n"
      "x,9.7,0,0,+0.51,0,0,0,1,0,0,0,17,0,0,0,\r\n";
  const FlightLogRead r = ParseFlightLogCsv(text);
  ASSERT_TRUE(r.log) << r.error;
  ASSERT_EQ(r.log->samples.size(), 2u);
  const FlightLogSample& s = r.log->samples[0];
  EXPECT_DOUBLE_EQ(s.t_s, 0.5);
  EXPECT_EQ(s.specific_force_B_mps2, Eigen::Vector3d(0.1, 0.2, 9.8));
  EXPECT_EQ(s.omega_B_radps, Eigen::Vector3d(1, 2, 3));
  EXPECT_DOUBLE_EQ(s.q_WB.w(), 1.0);  // 2 normalised
  EXPECT_DOUBLE_EQ(s.thrust_cmd_n, 17);
  EXPECT_EQ(s.tau_cmd_nm, Eigen::Vector3d(0.01, 0.02, 0.03));
  EXPECT_TRUE(r.log->columns.wrench_cmd);
  EXPECT_DOUBLE_EQ(r.log->samples[1].t_s, 0.51);
}

std::string Error(const std::string& text) {
  const FlightLogRead r = ParseFlightLogCsv(text, "log.csv");
  EXPECT_FALSE(r.log) << "accepted: " << text;
  return r.error;
}

TEST(FlightLogTest, ErrorsNameTheColumnAndLine) {
  EXPECT_EQ(Error(""), "log.csv: empty file: no header row (expected a CSV header such as t_s,q_w,...)");
  EXPECT_EQ(Error(kMinimalHeader), "log.csv: no data rows after the header");
  EXPECT_EQ(Error("t_s,q_w,q_x,q_y,omega_x_radps,omega_y_radps,omega_z_radps,f_x_mps2,f_z_mps2,rotor0_cmd_n\n"),
            "log.csv: missing required columns: q_z, f_y_mps2 (a flight log needs t_s, q_w, q_x, q_y, q_z, "
            "omega_{x,y,z}_radps, f_{x,y,z}_mps2)");
  EXPECT_EQ(Error("t_s,q_w,q_x,q_y,q_z,omega_x_radps,omega_y_radps,omega_z_radps,f_x_mps2,f_y_mps2,f_z_mps2\n"
                  "0,1,0,0,0,0,0,0,0,0,9.8\n"),
            "log.csv: no actuator columns: need rotor0_cmd_n..rotor3_cmd_n, motor0_u..motor3_u, or thrust_cmd_n "
            "with tau_x_cmd_nm, tau_y_cmd_nm, tau_z_cmd_nm");
  EXPECT_EQ(Error("t_s,q_w,q_x,q_y,q_z,omega_x_radps,omega_y_radps,omega_z_radps,f_x_mps2,f_y_mps2,f_z_mps2,"
                  "rotor0_cmd_n,rotor1_cmd_n,rotor3_cmd_n\n"),
            "log.csv: incomplete rotor commands columns: has rotor0_cmd_n but misses rotor2_cmd_n");
  const std::string row = "0,1,0,0,0,0,0,0,0,0,9.8,4,4,4,4\n";
  EXPECT_EQ(Error(std::string(kMinimalHeader) + row + "0.01,1,0,0,0,0,zero,0,0,0,9.8,4,4,4,4\n"),
            "log.csv: line 3, column omega_y_radps: not a number, got 'zero'");
  EXPECT_EQ(Error(std::string(kMinimalHeader) + row + "0.01,1,0,0,0,0,0,0,0,0,9.8,4,4,4\n"),
            "log.csv: line 3: 14 fields, the header has 15");
  EXPECT_EQ(Error(std::string(kMinimalHeader) + row + "0.01,1,0,0,0,0,0,0,0,nan,9.8,4,4,4,4\n"),
            "log.csv: line 3, column f_y_mps2: must be finite, got 'nan'");
  EXPECT_EQ(Error(std::string(kMinimalHeader) + row + "0.01,1,0,0,0,0,0,0,0,0,9.8,4,inf,4,4\n"),
            "log.csv: line 3, column rotor1_cmd_n: must be finite, got 'inf'");
  EXPECT_EQ(Error(std::string(kMinimalHeader) + row + "0,1,0,0,0,0,0,0,0,0,9.8,4,4,4,4\n"),
            "log.csv: line 3, column t_s: time must increase, got 0 after 0");
  EXPECT_EQ(Error(std::string(kMinimalHeader) + "0,0,0,0,0,0,0,0,0,0,9.8,4,4,4,4\n"),
            "log.csv: line 2: the quaternion q_w, q_x, q_y, q_z has norm 0.000000, not a rotation");
  EXPECT_EQ(Error("t_s,t_s\n"), "log.csv: line 1: column t_s appears twice in the header");
  EXPECT_EQ(Error(std::string(kMinimalHeader) + "0,1,0,0,0,0,0,0,0,0,9.8,4,4,4,1e400x\n"),
            "log.csv: line 2, column rotor3_cmd_n: not a number, got '1e400x'");
  EXPECT_EQ(Error(std::string(kMinimalHeader) + "0,1,0,0,0,0,0,0,0,0,9.8,4,4,4,1e400\n"),
            "log.csv: line 2, column rotor3_cmd_n: must be finite, got '1e400'");
}

TEST(FlightLogTest, FileErrorsNameThePath) {
  const FlightLogRead r = ReadFlightLogCsv("/nonexistent/dir/log.csv");
  EXPECT_FALSE(r.log);
  EXPECT_EQ(r.error, "cannot read flight log '/nonexistent/dir/log.csv': No such file or directory");
  const auto err = WriteFlightLogCsv(RandomLog(1, 1), "/proc/servobench_no/log.csv");
  ASSERT_FALSE(err.ok());
  EXPECT_NE(err.error().message.find("/proc/servobench_no"), std::string::npos) << err.error().message;
}

TEST(FlightLogTest, FileRoundTrip) {
  const auto dir = std::filesystem::temp_directory_path() / ("servobench_flight_log_" + std::to_string(::getpid()));
  const auto file = dir / "sub" / "log.csv";
  const FlightLog log = RandomLog(50, 3);
  ASSERT_TRUE(IsOk(WriteFlightLogCsv(log, file)));
  const FlightLogRead r = ReadFlightLogCsv(file);
  ASSERT_TRUE(r.log) << r.error;
  EXPECT_EQ(r.log->samples.size(), 50u);
  EXPECT_EQ(r.log->source, file.string());
  EXPECT_EQ(FormatFlightLogCsv(*r.log), FormatFlightLogCsv(log));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace servobench::estimation
