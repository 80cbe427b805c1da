// Time series and flight log CSV writers (plots: plots.cc).
//
// Speed: 100 vehicles x 4000 ticks x ~30 columns is 12 M numbers; iostream
// formatting would take seconds, so rows are formatted with std::to_chars
// into one buffer that is flushed to a FILE* in 1 MiB chunks.
#include "servobench/server/report/outputs.h"

#include "servobench/estimation/flight_log.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>
#include <vector>

namespace servobench::server {
namespace {

namespace fs = std::filesystem;

// (Built by append: GCC 12 warns falsely (-Wrestrict) on "'" + s + "'".)
std::string Quoted(const fs::path& p) {
  std::string out;
  out.reserve(p.native().size() + 2);
  out.push_back('\'');
  out.append(p.native());
  out.push_back('\'');
  return out;
}

Status MakeDirectory(const fs::path& dir) {
  if (dir.empty()) return {};
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return Error("cannot create directory " + Quoted(dir) + ": " + ec.message());
  if (!fs::is_directory(dir, ec)) return Error("cannot create directory " + Quoted(dir) + ": not a directory");
  return {};
}

// A FILE* with a formatting buffer. Numbers in shortest round-trip form.
class CsvFile {
 public:
  explicit CsvFile(const fs::path& path) : path_(path) {
    file_ = std::fopen(path.c_str(), "wb");
    if (file_ == nullptr) error_ = "cannot open " + Quoted(path) + " for writing: " + std::strerror(errno);
    buf_.reserve(kFlushBytes + 4096);
  }
  CsvFile(const CsvFile&) = delete;
  CsvFile& operator=(const CsvFile&) = delete;
  ~CsvFile() {
    if (file_ != nullptr) std::fclose(file_);
  }
  [[nodiscard]] bool ok() const { return error_.empty(); }

  void Text(std::string_view s) { buf_.append(s); }
  void Sep() { buf_.push_back(','); }
  void EndRow() {
    buf_.push_back('\n');
    if (buf_.size() >= kFlushBytes) Flush();
  }
  void Num(double x) {
    char tmp[32];
    const auto r = std::to_chars(tmp, tmp + sizeof tmp, x);
    buf_.append(tmp, r.ptr);
  }
  void Int(long long x) {
    char tmp[24];
    const auto r = std::to_chars(tmp, tmp + sizeof tmp, x);
    buf_.append(tmp, r.ptr);
  }
  // ",x" forms, the common case in a row.
  void CNum(double x) {
    Sep();
    Num(x);
  }
  void CInt(long long x) {
    Sep();
    Int(x);
  }
  void CVec3(const Eigen::Vector3d& v) {
    CNum(v.x());
    CNum(v.y());
    CNum(v.z());
  }
  void CVec4(const Eigen::Vector4d& v) {
    for (int i = 0; i < 4; ++i) CNum(v[i]);
  }
  // w, x, y, z (the order of both headers).
  void CQuat(const Eigen::Quaterniond& q) {
    CNum(q.w());
    CNum(q.x());
    CNum(q.y());
    CNum(q.z());
  }

  // Flushes and closes; the error names the path.
  Status Close() {
    if (!ok()) return Error(error_);
    Flush();
    const int rc = std::fclose(file_);
    file_ = nullptr;
    if (rc != 0 && error_.empty()) error_ = "cannot write " + Quoted(path_) + ": " + std::strerror(errno);
    if (!error_.empty()) return Error(error_);
    return {};
  }

 private:
  static constexpr std::size_t kFlushBytes = 1 << 20;
  void Flush() {
    if (file_ == nullptr || buf_.empty()) return;
    if (std::fwrite(buf_.data(), 1, buf_.size(), file_) != buf_.size() && error_.empty()) {
      error_ = "cannot write " + Quoted(path_) + ": " + std::strerror(errno);
    }
    buf_.clear();
  }

  fs::path path_;
  std::FILE* file_ = nullptr;
  std::string error_;
  std::string buf_;
};

constexpr std::string_view kTimeSeriesHeader =
    "t_s,segment,"
    "p_W_m_x,p_W_m_y,p_W_m_z,v_W_mps_x,v_W_mps_y,v_W_mps_z,"
    "q_WB_w,q_WB_x,q_WB_y,q_WB_z,roll_rad,pitch_rad,yaw_rad,"
    "omega_B_radps_x,omega_B_radps_y,omega_B_radps_z,"
    "specific_force_B_mps2_x,specific_force_B_mps2_y,specific_force_B_mps2_z,"
    "v_c_x_mps,v_c_y_mps,v_c_z_mps,w_c_x_radps,w_c_y_radps,w_c_z_radps,"
    "v_ref_W_mps_x,v_ref_W_mps_y,v_ref_W_mps_z,"
    "tau_x_cmd_nm,tau_y_cmd_nm,tau_z_cmd_nm,thrust_cmd_n,"
    "rotor0_cmd_n,rotor1_cmd_n,rotor2_cmd_n,rotor3_cmd_n,"
    "rotor0_thrust_n,rotor1_thrust_n,rotor2_thrust_n,rotor3_thrust_n,"
    "feature_rms_px,num_visible,num_used,"
    "solve_us,iterations,mpc_status,mpc_solved,fallback,features_lost,mixer_saturated";


Status WriteVehicleTimeSeries(const VehicleRecording& v, const fs::path& file) {
  CsvFile out(file);
  if (!out.ok()) return out.Close();
  out.Text(kTimeSeriesHeader);
  for (int i = 0; i < v.num_points; ++i) {
    const std::string f = ",f" + std::to_string(i);
    out.Text(f + "_u_px");
    out.Text(f + "_v_px");
    out.Text(f + "_err_px");
  }
  out.EndRow();
  const bool has_pixels =
      v.feature_px.size() >= v.ticks.size() * static_cast<std::size_t>(std::max(v.num_points, 0));
  for (std::size_t k = 0; k < v.ticks.size(); ++k) {
    const TickRecord& r = v.ticks[k];
    out.Num(r.t_s);
    out.CInt(r.segment);
    out.CVec3(r.p_W_m);
    out.CVec3(r.v_W_mps);
    out.CQuat(r.q_WB);
    out.CVec3(r.rpy_rad);
    out.CVec3(r.omega_B_radps);
    out.CVec3(r.specific_force_B_mps2);
    for (int i = 0; i < 6; ++i) out.CNum(r.v_c[i]);
    out.CVec3(r.v_ref_W_mps);
    out.CVec4(r.wrench_cmd);  // tau_x, tau_y, tau_z, nu_z: the header's order
    out.CVec4(r.rotor_cmd_n);
    out.CVec4(r.rotor_thrust_n);
    out.CNum(r.feature_rms_px);
    out.CInt(r.num_visible);
    out.CInt(r.num_used);
    out.CNum(r.solve_us);
    out.CInt(r.iterations);
    out.CInt(r.mpc_status);
    out.CInt(r.mpc_solved ? 1 : 0);
    out.CInt(r.fallback ? 1 : 0);
    out.CInt(r.features_lost ? 1 : 0);
    out.CInt(r.mixer_saturated ? 1 : 0);
    const SegmentRecord* seg = (r.segment >= 0 && static_cast<std::size_t>(r.segment) < v.segments.size())
                                   ? &v.segments[static_cast<std::size_t>(r.segment)]
                                   : nullptr;
    for (int i = 0; i < v.num_points; ++i) {
      const Eigen::Vector2d px = has_pixels ? v.pixel(static_cast<std::int64_t>(k), i)
                                            : Eigen::Vector2d::Constant(std::nan(""));
      double err = std::nan("");
      if (seg != nullptr && static_cast<std::size_t>(i) < seg->goal_px.size()) {
        err = (px - seg->goal_px[static_cast<std::size_t>(i)]).norm();
      }
      out.CNum(px.x());
      out.CNum(px.y());
      out.CNum(err);
    }
    out.EndRow();
  }
  return out.Close();
}

// Runs job(i) for i in [0, n) on up to 8 threads (one file per job, no
// shared state); returns the error of the lowest failing index, so the
// message does not depend on the thread count.
template <class Job>
Status ForEachVehicle(std::size_t n, const Job& job) {
  std::vector<Status> errors(n);
  const std::size_t threads =
      std::min<std::size_t>({n, 8, static_cast<std::size_t>(std::max(1u, std::thread::hardware_concurrency()))});
  if (threads <= 1) {
    for (std::size_t i = 0; i < n; ++i) errors[i] = job(i);
  } else {
    std::vector<std::thread> pool;
    pool.reserve(threads);
    for (std::size_t w = 0; w < threads; ++w) {
      pool.emplace_back([&, w] {
        for (std::size_t i = w; i < n; i += threads) errors[i] = job(i);
      });
    }
    for (std::thread& t : pool) t.join();
  }
  for (Status& e : errors) {
    if (!e) return e;
  }
  return {};
}

}  // namespace

std::string FileSafeName(const std::string& name) {
  std::string s = name.empty() ? std::string("vehicle") : name;
  for (char& c : s) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '-';
    if (!ok) c = '_';
  }
  if (s == "." || s == "..") s = "_";
  return s;
}

Status WriteTimeSeriesCsv(const EpisodeRecording& recording, const fs::path& dir) {
  if (Status err = MakeDirectory(dir); !err) return Error("time series: " + err.error().message);
  return ForEachVehicle(recording.vehicles.size(), [&](std::size_t i) -> Status {
    const VehicleRecording& v = recording.vehicles[i];
    if (Status err = WriteVehicleTimeSeries(v, dir / (FileSafeName(v.name) + ".csv")); !err)
      return Error("time series: " + err.error().message);
    return {};
  });
}

estimation::FlightLog ToFlightLog(const VehicleRecording& vehicle) {
  estimation::FlightLog log;
  log.columns.position = true;
  log.columns.velocity = true;
  log.columns.wrench_cmd = true;
  log.columns.rotor_cmd = true;
  log.columns.rotor_thrust = true;
  log.source = vehicle.name;
  log.samples.reserve(vehicle.ticks.size());
  for (const TickRecord& r : vehicle.ticks) {
    estimation::FlightLogSample s;
    s.t_s = r.t_s;
    s.p_W_m = r.p_W_m;  // the truth: the simulated estimator has no position
    s.v_W_mps = r.est_v_W_mps;
    s.q_WB = r.est_q_WB;
    s.omega_B_radps = r.est_omega_B_radps;
    s.specific_force_B_mps2 = r.est_specific_force_B_mps2;
    s.thrust_cmd_n = r.wrench_cmd[3];
    s.tau_cmd_nm = r.wrench_cmd.head<3>();
    s.rotor_cmd_n = r.rotor_cmd_n;
    s.rotor_thrust_n = r.rotor_thrust_n;
    log.samples.push_back(s);
  }
  return log;
}

Status WriteFlightLogCsv(const VehicleRecording& vehicle, const fs::path& file) {
  if (Status err = MakeDirectory(file.parent_path()); !err) return Error("flight log: " + err.error().message);
  if (Status err = estimation::WriteFlightLogCsv(ToFlightLog(vehicle), file); !err) return Error("flight log: " + err.error().message);
  return {};
}

fs::path FlightLogPath(const fs::path& file, const std::string& vehicle_name, std::size_t num_vehicles) {
  if (num_vehicles <= 1) return file;
  fs::path p = file;
  p.replace_filename(file.stem().string() + "_" + FileSafeName(vehicle_name) + file.extension().string());
  return p;
}

Status WriteFlightLogs(const EpisodeRecording& recording, const fs::path& file) {
  // Create the directory once, before the threads race to do it.
  if (Status err = MakeDirectory(file.parent_path()); !err) return Error("flight log: " + err.error().message);
  return ForEachVehicle(recording.vehicles.size(), [&](std::size_t i) {
    const VehicleRecording& v = recording.vehicles[i];
    return WriteFlightLogCsv(v, FlightLogPath(file, v.name, recording.vehicles.size()));
  });
}

}  // namespace servobench::server
