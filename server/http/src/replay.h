// Time series of a stored run job for the dashboard's plots. Nothing of a
// flight but its metrics is stored; runs are deterministic (same scenario
// text and seed: the same flight, docs/architecture.md), so the series are
// recomputed by replaying the stored scenario with the stored seed, on one
// thread of the dashboard's own (one replay at a time, so replays never
// take more than one core from the workers), and down-sampled for plotting.
// The last few are kept in memory.
//
// What is kept per vehicle (the paper's Fig. 3 panels): feature RMS error
// (px) over time, the vehicle's world velocity and the velocity reference
// x*, the image-plane tracks of the features with their goal pixels, the
// MPC solve times of every tick (for the histogram), the segments.
#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <utility>  // before Asio (Boost 1.74's awaitable.hpp)

#include <boost/asio.hpp>
#include <nlohmann/json.hpp>

#include "servobench/estimation/flight_log.h"
#include "servobench/server/service/job.h"

namespace servobench::server::http {

struct VehicleSeries {
  std::string name;
  std::string controller;
  int image_width_px = 0;
  int image_height_px = 0;
  std::vector<double> t_s;
  std::vector<double> feature_rms_px;                 // NaN: no feature visible
  std::vector<std::array<double, 3>> v_W_mps;
  std::vector<std::array<double, 3>> v_ref_W_mps;
  std::vector<std::vector<std::array<double, 2>>> tracks_px;  // [point][sample], NaN when out of view
  std::vector<std::array<double, 2>> goal_px;          // of the first segment
  std::vector<double> solve_us;                        // every tick with a QP (not down-sampled)
  struct Segment {
    std::string name;
    double start_s = 0.0;
    double end_s = 0.0;
  };
  std::vector<Segment> segments;
  // The full flight log of the replay (every tick, the columns of
  // `servobench run --log`), for the job page's download; null beyond the
  // first kMaxFlightLogVehicles vehicles of a job, to bound the cache.
  std::shared_ptr<const estimation::FlightLog> flight_log;
};
inline constexpr int kMaxFlightLogVehicles = 8;

struct Replay {
  std::uint64_t seed = 0;
  std::vector<VehicleSeries> vehicles;
};

// JSON of one vehicle's series (GET /api/jobs/{id}/timeseries): t_s,
// feature_rms_px, v_W_mps, v_ref_W_mps ([x, y, z] rows), tracks_px
// ([point][[u, v]]), goal_px, segments, solve_us histogram counts.
[[nodiscard]] nlohmann::json ToJson(const VehicleSeries& series);

// The replay of `record` down-sampled to at most max_points samples per
// vehicle, or the Error that says why the job cannot be replayed (remote
// controllers, Monte Carlo, a scenario that no longer loads).
[[nodiscard]] Result<Replay> ReplayJob(const std::string& scenario_yaml, const std::string& options_json,
                                       const JobLimits& limits, int max_points,
                                       const std::atomic<bool>* cancel = nullptr);

class Replayer {
 public:
  using Done = std::function<void(std::shared_ptr<const Replay>, std::string error)>;
  Replayer(boost::asio::io_context& io, JobLimits limits, int cache_jobs);
  ~Replayer();  // stops and joins the thread
  Replayer(const Replayer&) = delete;
  Replayer& operator=(const Replayer&) = delete;

  // On the I/O thread; `done` runs there (at once when cached).
  void Get(const std::string& job_id, const std::string& scenario_yaml, const std::string& options_json, Done done);
  void Stop();

 private:
  struct Task {
    std::string job_id, yaml, options;
  };
  void Loop();
  void OnDone(const std::string& job_id, std::shared_ptr<const Replay> replay, const std::string& error);

  boost::asio::io_context& io_;
  JobLimits limits_;
  int cache_jobs_;
  // I/O thread only.
  std::list<std::pair<std::string, std::shared_ptr<const Replay>>> cache_;  // most recent first
  std::map<std::string, std::vector<Done>> waiting_;
  // Shared with the replay thread.
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Task> tasks_;
  bool stop_ = false;
  std::atomic<bool> cancel_{false};  // set by Stop(): a replay in progress ends early (and is dropped)
  std::thread thread_;
};

}  // namespace servobench::server::http
