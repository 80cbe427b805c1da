// Output files of `servobench run`: the flight log is read back by the
// identification, so its columns and its numbers must round-trip
// exactly; the time series is what users load into their own tools; the
// plots must be real PNGs and a missing gnuplot a clear error, not a crash.
#include "result_value.h"
#include "servobench/server/report/outputs.h"

#include "servobench/estimation/flight_log.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "files.h"

using servobench::testing::IsOk;

namespace servobench::server {
namespace {

namespace fs = std::filesystem;
using servobench::testing::FreshDir;  // under this process's scratch root, removed after the last test
using servobench::testing::ReadLines;

// Values that need all 17 digits to round-trip.
double Awkward(std::int64_t k, int c) { return std::sqrt(2.0 + k) * (c + 1) / 3.0 + 1e-9 * k; }

VehicleRecording MakeVehicle(const std::string& name, std::int64_t n_ticks, int points) {
  VehicleRecording v;
  v.name = name;
  v.controller = "ibvs_mpc";
  v.kind = "quadrotor";
  v.num_points = points;
  v.tilt_limit_rad = 0.35;
  const std::int64_t half = n_ticks / 2;
  for (int s = 0; s < 2; ++s) {
    SegmentRecord seg;
    seg.name = s == 0 ? "approach" : "left";
    seg.first_tick = s == 0 ? 0 : half;
    seg.end_tick = s == 0 ? half : n_ticks;
    seg.start_time_s = static_cast<double>(seg.first_tick) * 0.01;
    seg.end_time_s = static_cast<double>(seg.end_tick) * 0.01;
    seg.start_p_W_m = Eigen::Vector3d(0.0, 0.5 * s, 1.0);
    seg.goal_p_W_m = Eigen::Vector3d(0.0, 0.5 * (s + 1), 1.0);
    for (int i = 0; i < points; ++i) seg.goal_px.emplace_back(600.0 + 50.0 * i + 100.0 * s, 340.0 + 20.0 * i);
    v.segments.push_back(seg);
  }
  v.Reserve(n_ticks, points);
  for (std::int64_t k = 0; k < n_ticks; ++k) {
    TickRecord r;
    r.t_s = 0.01 * static_cast<double>(k);
    r.segment = k < half ? 0 : 1;
    const double t = r.t_s;
    r.p_W_m = Eigen::Vector3d(0.1 * std::sin(t), 0.5 * (1.0 - std::exp(-t / 2.0)), 1.0 + 0.01 * std::cos(t));
    r.v_W_mps = Eigen::Vector3d(Awkward(k, 0), Awkward(k, 1), Awkward(k, 2));
    r.q_WB = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * std::sin(t), Eigen::Vector3d::UnitX()));
    r.rpy_rad = Eigen::Vector3d(0.1 * std::sin(t), 0.0, 0.0);
    r.omega_B_radps = Eigen::Vector3d(Awkward(k, 3), -Awkward(k, 4), 1e-300 * k);
    r.specific_force_B_mps2 = Eigen::Vector3d(0.0, 0.0, 9.81 + Awkward(k, 5));
    // The estimator's view (what the flight log holds) differs from the truth.
    r.est_v_W_mps = r.v_W_mps + Eigen::Vector3d(Awkward(k, 14), 0.0, -Awkward(k, 15));
    r.est_q_WB = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * std::sin(t) + 1e-3, Eigen::Vector3d::UnitX()));
    r.est_omega_B_radps = r.omega_B_radps + Eigen::Vector3d::Constant(Awkward(k, 16));
    r.est_specific_force_B_mps2 = r.specific_force_B_mps2 + Eigen::Vector3d(Awkward(k, 17), 0.0, 0.0);
    r.v_c(0) = Awkward(k, 6);
    r.v_ref_W_mps = Eigen::Vector3d(0.0, 0.2 * std::exp(-t / 2.0), 0.0);
    r.wrench_cmd = Eigen::Vector4d(Awkward(k, 7), Awkward(k, 8), Awkward(k, 9), 14.715 + Awkward(k, 10));
    r.rotor_cmd_n = Eigen::Vector4d::Constant(3.67875) + Eigen::Vector4d(Awkward(k, 11), 0, 0, 0);
    r.rotor_thrust_n = Eigen::Vector4d::Constant(3.6) - Eigen::Vector4d(0, 0, 0, Awkward(k, 12));
    r.feature_rms_px = 100.0 * std::exp(-t / 2.0);
    r.num_visible = points;
    r.num_used = points;
    r.mpc_solved = true;
    r.solve_us = 1.5 + Awkward(k, 13);
    r.features_lost = (k % 97 == 0);
    v.ticks.push_back(r);
    for (int i = 0; i < points; ++i) {
      // Feature 1 leaves the image for a while: NaN pixels.
      if (i == 1 && k > n_ticks / 3 && k < n_ticks / 3 + 50) {
        v.feature_px.emplace_back(std::nan(""), std::nan(""));
      } else {
        v.feature_px.emplace_back(600.0 + 50.0 * i + 200.0 * std::exp(-t / 2.0), 340.0 + 20.0 * i + Awkward(k, i));
      }
    }
  }
  return v;
}

EpisodeRecording MakeRun(int vehicles, std::int64_t ticks, int points = 4) {
  EpisodeRecording rec;
  rec.scenario_name = "synthetic";
  rec.sim_time_s = 0.01 * static_cast<double>(ticks);
  rec.wall_time_s = 0.1;
  for (int i = 0; i < vehicles; ++i) rec.vehicles.push_back(MakeVehicle("quad" + std::to_string(i), ticks, points));
  return rec;
}

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string f; std::getline(ss, f, ',');) out.push_back(f);
  return out;
}

double Parse(const std::string& field) {
  char* end = nullptr;
  const double x = std::strtod(field.c_str(), &end);
  EXPECT_EQ(*end, '\0') << "not a number: " << field;
  return x;
}

// Whether a file starts with the 8-byte PNG signature and has content past it.
bool IsPng(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  static const unsigned char kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  return in.gcount() == 8 && std::memcmp(sig, kSig, 8) == 0 && fs::file_size(p) > 1000;
}

// A path below a regular file can never be created, even as root.
fs::path Unwritable() {
  const fs::path base = FreshDir("unwritable");
  fs::create_directories(base);
  const fs::path file = base / "a_file";
  std::ofstream(file) << "x";
  return file / "sub";
}

TEST(OutputsTest, FlightLogHasDocumentedColumnsAndRoundTripsExactly) {
  // Identification fits a model to these numbers: any rounding in the log
  // would be a model error. strtod of each field must give the double back.
  const VehicleRecording v = MakeVehicle("quad0", 500, 4);
  const fs::path file = FreshDir("flight") / "nested" / "log.csv";
  ASSERT_TRUE(IsOk(WriteFlightLogCsv(v, file)));
  const std::vector<std::string> lines = ReadLines(file);
  ASSERT_EQ(lines.size(), 501u);
  EXPECT_EQ(lines[0],
            "t_s,p_x_m,p_y_m,p_z_m,v_x_mps,v_y_mps,v_z_mps,q_w,q_x,q_y,q_z,"
            "omega_x_radps,omega_y_radps,omega_z_radps,f_x_mps2,f_y_mps2,f_z_mps2,"
            "thrust_cmd_n,tau_x_cmd_nm,tau_y_cmd_nm,tau_z_cmd_nm,"
            "rotor0_cmd_n,rotor1_cmd_n,rotor2_cmd_n,rotor3_cmd_n,"
            "rotor0_thrust_n,rotor1_thrust_n,rotor2_thrust_n,rotor3_thrust_n");
  for (std::size_t k = 0; k < v.ticks.size(); ++k) {
    const TickRecord& r = v.ticks[k];
    const std::vector<std::string> f = Split(lines[k + 1]);
    ASSERT_EQ(f.size(), 29u);
    std::vector<double> expect = {r.t_s};
    for (int i = 0; i < 3; ++i) expect.push_back(r.p_W_m[i]);
    for (int i = 0; i < 3; ++i) expect.push_back(r.est_v_W_mps[i]);
    expect.insert(expect.end(), {r.est_q_WB.w(), r.est_q_WB.x(), r.est_q_WB.y(), r.est_q_WB.z()});
    for (int i = 0; i < 3; ++i) expect.push_back(r.est_omega_B_radps[i]);
    for (int i = 0; i < 3; ++i) expect.push_back(r.est_specific_force_B_mps2[i]);
    expect.insert(expect.end(), {r.wrench_cmd[3], r.wrench_cmd[0], r.wrench_cmd[1], r.wrench_cmd[2]});
    for (int i = 0; i < 4; ++i) expect.push_back(r.rotor_cmd_n[i]);
    for (int i = 0; i < 4; ++i) expect.push_back(r.rotor_thrust_n[i]);
    for (std::size_t c = 0; c < expect.size(); ++c) {
      ASSERT_EQ(Parse(f[c]), expect[c]) << "row " << k << " column " << c << ": " << f[c];
    }
  }
  // And the reader identification uses gives the same numbers back.
  const estimation::FlightLogRead read = estimation::ReadFlightLogCsv(file);
  ASSERT_TRUE(read.log) << read.error;
  ASSERT_EQ(read.log->samples.size(), v.ticks.size());
  EXPECT_TRUE(read.log->columns.position && read.log->columns.velocity && read.log->columns.wrench_cmd &&
              read.log->columns.rotor_cmd && read.log->columns.rotor_thrust && !read.log->columns.motor_u);
  for (std::size_t k = 0; k < v.ticks.size(); ++k) {
    const TickRecord& r = v.ticks[k];
    const estimation::FlightLogSample& s = read.log->samples[k];
    ASSERT_EQ(s.t_s, r.t_s);
    ASSERT_EQ(s.p_W_m, r.p_W_m);
    ASSERT_EQ(s.v_W_mps, r.est_v_W_mps);
    ASSERT_NEAR((s.q_WB.coeffs() - r.est_q_WB.coeffs()).norm(), 0.0, 1e-15);
    ASSERT_EQ(s.omega_B_radps, r.est_omega_B_radps);
    ASSERT_EQ(s.specific_force_B_mps2, r.est_specific_force_B_mps2);
    ASSERT_EQ(s.thrust_cmd_n, r.wrench_cmd[3]);
    ASSERT_EQ(s.tau_cmd_nm, r.wrench_cmd.head<3>());
    ASSERT_EQ(s.rotor_cmd_n, r.rotor_cmd_n);
    ASSERT_EQ(s.rotor_thrust_n, r.rotor_thrust_n);
  }
}

TEST(OutputsTest, FlightLogsOfSeveralVehiclesGetOneFileEach) {
  const EpisodeRecording rec = MakeRun(2, 20);
  const fs::path file = FreshDir("flight_many") / "log.csv";
  ASSERT_TRUE(IsOk(WriteFlightLogs(rec, file)));
  EXPECT_EQ(ReadLines(file.parent_path() / "log_quad0.csv").size(), 21u);
  EXPECT_EQ(ReadLines(file.parent_path() / "log_quad1.csv").size(), 21u);
  EXPECT_EQ(FlightLogPath(file, "x", 1), file);
}

TEST(OutputsTest, TimeSeriesHasEveryFieldAndFeatureColumns) {
  // Every recorded field is in the CSV, so nothing the episode measured is
  // lost to a user's own analysis; NaN pixels (out of view) stay NaN.
  const EpisodeRecording rec = MakeRun(2, 300, 4);
  const fs::path dir = FreshDir("timeseries") / "csv";
  ASSERT_TRUE(IsOk(WriteTimeSeriesCsv(rec, dir)));
  for (const VehicleRecording& v : rec.vehicles) {
    const std::vector<std::string> lines = ReadLines(dir / (v.name + ".csv"));
    ASSERT_EQ(lines.size(), 301u);
    const std::vector<std::string> header = Split(lines[0]);
    ASSERT_EQ(header.size(), 52u + 3u * 4u);
    auto col = [&](const std::string& name) {
      const auto it = std::find(header.begin(), header.end(), name);
      EXPECT_NE(it, header.end()) << name;
      return static_cast<std::size_t>(it - header.begin());
    };
    for (const char* name : {"t_s", "segment", "p_W_m_x", "q_WB_w", "roll_rad", "omega_B_radps_z",
                             "specific_force_B_mps2_z", "v_c_x_mps", "w_c_z_radps", "v_ref_W_mps_y", "thrust_cmd_n",
                             "rotor3_cmd_n", "rotor3_thrust_n", "feature_rms_px", "solve_us", "features_lost",
                             "mixer_saturated", "f0_u_px", "f3_v_px", "f3_err_px"}) {
      col(name);
    }
    for (std::size_t k = 0; k < v.ticks.size(); ++k) {
      const std::vector<std::string> f = Split(lines[k + 1]);
      ASSERT_EQ(f.size(), header.size()) << "row " << k;
      const TickRecord& r = v.ticks[k];
      EXPECT_EQ(Parse(f[col("v_W_mps_y")]), r.v_W_mps.y());
      EXPECT_EQ(Parse(f[col("tau_z_cmd_nm")]), r.wrench_cmd[2]);
      EXPECT_EQ(Parse(f[col("thrust_cmd_n")]), r.wrench_cmd[3]);
      EXPECT_EQ(Parse(f[col("v_c_x_mps")]), r.v_c(0));
      EXPECT_EQ(Parse(f[col("features_lost")]), r.features_lost ? 1.0 : 0.0);
      EXPECT_EQ(Parse(f[col("segment")]), r.segment);
      const Eigen::Vector2d px = v.pixel(static_cast<std::int64_t>(k), 1);
      const double u = Parse(f[col("f1_u_px")]);
      if (std::isnan(px.x())) {
        EXPECT_TRUE(std::isnan(u));
        EXPECT_TRUE(std::isnan(Parse(f[col("f1_err_px")])));
      } else {
        EXPECT_EQ(u, px.x());
        EXPECT_EQ(Parse(f[col("f1_err_px")]),
                  (px - v.segments[static_cast<std::size_t>(r.segment)].goal_px[1]).norm());
      }
    }
  }
}

TEST(OutputsTest, UnwritableDirectoryIsAnErrorNamingThePath) {
  // A bad --csv / --log / --plots argument must give a message the user can act on.
  const fs::path bad = Unwritable();
  const EpisodeRecording rec = MakeRun(1, 10);
  const auto ts = WriteTimeSeriesCsv(rec, bad);
  ASSERT_FALSE(ts.ok());
  EXPECT_NE(ts.error().message.find(bad.string()), std::string::npos) << ts.error().message;
  const auto fl = WriteFlightLogCsv(rec.vehicles[0], bad / "log.csv");
  ASSERT_FALSE(fl.ok());
  EXPECT_NE(fl.error().message.find(bad.string()), std::string::npos) << fl.error().message;
  const auto pl = WritePlots(rec, ComputeMetrics(rec, MetricsSpec{}), bad);
  ASSERT_FALSE(pl.ok());
  EXPECT_NE(pl.error().message.find(bad.string()), std::string::npos) << pl.error().message;
}

TEST(OutputsTest, PlotsAreValidPngsAndLeaveNoTemporaries) {
  // gnuplot is installed by tools/setup.sh: without it this test fails.
  EpisodeRecording rec = MakeRun(3, 3000, 4);
  rec.vehicles[2].name = "odd name/with slash";
  const RunMetrics metrics = ComputeMetrics(rec, MetricsSpec{});
  const fs::path dir = FreshDir("plots");
  const auto err = WritePlots(rec, metrics, dir);
  ASSERT_TRUE(IsOk(err));
  std::size_t files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    ++files;
    EXPECT_EQ(entry.path().extension(), ".png") << entry.path();
    EXPECT_TRUE(IsPng(entry.path())) << entry.path();
  }
  EXPECT_EQ(files, 12u);
  for (const std::string name : {"quad0", "quad1", "odd_name_with_slash"}) {
    for (const std::string kind : {"feature_error", "velocity", "image_plane", "path"}) {
      EXPECT_TRUE(fs::exists(dir / (name + "_" + kind + ".png"))) << name << " " << kind;
    }
  }
}

TEST(OutputsTest, PlotsOfDegenerateRecordingsDoNotFail) {
  // A vehicle that recorded nothing, or never saw a feature, still gets its
  // four (empty) plots rather than an error that hides the other vehicles' plots.
  EpisodeRecording rec = MakeRun(2, 50, 4);
  rec.vehicles[0].ticks.clear();
  rec.vehicles[0].feature_px.clear();
  for (auto& px : rec.vehicles[1].feature_px) px = Eigen::Vector2d::Constant(std::nan(""));
  for (auto& r : rec.vehicles[1].ticks) r.feature_rms_px = std::nan("");
  const fs::path dir = FreshDir("plots_degenerate");
  const auto err = WritePlots(rec, ComputeMetrics(rec, MetricsSpec{}), dir);
  ASSERT_TRUE(IsOk(err));
  for (const std::string name : {"quad0", "quad1"}) {
    for (const std::string kind : {"feature_error", "velocity", "image_plane", "path"}) {
      EXPECT_TRUE(IsPng(dir / (name + "_" + kind + ".png"))) << name << " " << kind;
    }
  }
}

TEST(OutputsTest, MissingGnuplotIsAClearError) {
  const char* old = std::getenv("PATH");
  const std::string saved = old != nullptr ? old : "";
  ::setenv("PATH", "/nonexistent", 1);
  const EpisodeRecording rec = MakeRun(1, 10);
  const auto err = WritePlots(rec, ComputeMetrics(rec, MetricsSpec{}), FreshDir("plots_nognuplot"));
  ::setenv("PATH", saved.c_str(), 1);
  ASSERT_FALSE(err.ok());
  EXPECT_EQ(err.error().message, "plots: gnuplot not found; install gnuplot-nox");
}

TEST(OutputsTest, FailingGnuplotIsReportedWithItsMessage) {
  // A gnuplot that fails (old version, broken fonts) must surface its own
  // message, and leave no temporary files behind.
  const fs::path bin = FreshDir("fake_gnuplot_bin");
  fs::create_directories(bin);
  {
    std::ofstream script(bin / "gnuplot");
    script << "#!/bin/sh\necho 'line 3: unknown terminal pngcairo' >&2\nexit 3\n";
  }
  fs::permissions(bin / "gnuplot", fs::perms::owner_all);
  const char* old = std::getenv("PATH");
  const std::string saved = old != nullptr ? old : "";
  ::setenv("PATH", (bin.string() + ":/bin:/usr/bin").c_str(), 1);
  const EpisodeRecording rec = MakeRun(1, 10);
  const fs::path dir = FreshDir("plots_failing");
  const auto err = WritePlots(rec, ComputeMetrics(rec, MetricsSpec{}), dir);
  ::setenv("PATH", saved.c_str(), 1);
  ASSERT_FALSE(err.ok());
  EXPECT_NE(err.error().message.find("exit 3"), std::string::npos) << err.error().message;
  EXPECT_NE(err.error().message.find("unknown terminal pngcairo"), std::string::npos) << err.error().message;
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(OutputsTest, FileSafeNames) {
  EXPECT_EQ(FileSafeName("quad-0.a_b"), "quad-0.a_b");
  EXPECT_EQ(FileSafeName("a/b c"), "a_b_c");
  EXPECT_EQ(FileSafeName(".."), "_");
  EXPECT_EQ(FileSafeName(""), "vehicle");
}

}  // namespace
}  // namespace servobench::server
