#include "replay.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "servobench/controllers/controller.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/report/outputs.h"

namespace servobench::server::http {
namespace {

using json = nlohmann::json;

json Num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

VehicleSeries Downsample(const VehicleRecording& v, int max_points) {
  VehicleSeries s;
  s.name = v.name;
  s.controller = v.controller;
  s.image_width_px = v.image_width_px;
  s.image_height_px = v.image_height_px;
  const auto n = static_cast<std::int64_t>(v.ticks.size());
  const std::int64_t stride = std::max<std::int64_t>(1, (n + max_points - 1) / std::max(1, max_points));
  s.tracks_px.resize(static_cast<std::size_t>(v.num_points));
  for (std::int64_t k = 0; k < n; k += stride) {
    const TickRecord& t = v.ticks[static_cast<std::size_t>(k)];
    s.t_s.push_back(t.t_s);
    s.feature_rms_px.push_back(t.feature_rms_px);
    s.v_W_mps.push_back({t.v_W_mps.x(), t.v_W_mps.y(), t.v_W_mps.z()});
    s.v_ref_W_mps.push_back({t.v_ref_W_mps.x(), t.v_ref_W_mps.y(), t.v_ref_W_mps.z()});
    for (int p = 0; p < v.num_points; ++p) {
      const Eigen::Vector2d& px = v.feature_px[static_cast<std::size_t>(k * v.num_points + p)];
      s.tracks_px[static_cast<std::size_t>(p)].push_back({px.x(), px.y()});
    }
  }
  for (const TickRecord& t : v.ticks) {
    if (t.mpc_solved && t.solve_us > 0.0) s.solve_us.push_back(t.solve_us);
  }
  if (!v.segments.empty()) {
    for (const Eigen::Vector2d& g : v.segments.front().goal_px) s.goal_px.push_back({g.x(), g.y()});
  }
  for (const SegmentRecord& seg : v.segments) s.segments.push_back({seg.name, seg.start_time_s, seg.end_time_s});
  return s;
}

}  // namespace

json ToJson(const VehicleSeries& s) {
  json rms = json::array(), v = json::array(), vref = json::array(), tracks = json::array(), goal = json::array();
  for (double x : s.feature_rms_px) rms.push_back(Num(x));
  for (const auto& r : s.v_W_mps) v.push_back({Num(r[0]), Num(r[1]), Num(r[2])});
  for (const auto& r : s.v_ref_W_mps) vref.push_back({Num(r[0]), Num(r[1]), Num(r[2])});
  for (const auto& track : s.tracks_px) {
    json one = json::array();
    for (const auto& p : track) one.push_back({Num(p[0]), Num(p[1])});
    tracks.push_back(std::move(one));
  }
  for (const auto& g : s.goal_px) goal.push_back({Num(g[0]), Num(g[1])});
  json segments = json::array();
  for (const auto& seg : s.segments) segments.push_back({{"name", seg.name}, {"start_s", seg.start_s}, {"end_s", seg.end_s}});
  return {{"vehicle", s.name},       {"controller", s.controller},   {"image_width_px", s.image_width_px},
          {"image_height_px", s.image_height_px}, {"t_s", s.t_s},   {"feature_rms_px", rms},
          {"v_W_mps", v},            {"v_ref_W_mps", vref},          {"tracks_px", tracks},
          {"goal_px", goal},         {"segments", segments},         {"solve_us_count", s.solve_us.size()}};
}

Result<Replay> ReplayJob(const std::string& scenario_yaml, const std::string& options_json, const JobLimits& limits,
                 int max_points, const std::atomic<bool>* cancel) {
  JobCheck check = CheckScenario(scenario_yaml, limits);
  if (!check.scenario) return Error("the stored scenario does not load: " + check.error);
  for (const VehicleSpec& v : check.scenario->vehicles) {
    if (v.controller.type == controllers::kRemoteControllerType) {
      return Error("vehicle " + v.name + " has a remote controller: its flight cannot be replayed");
    }
  }
  EpisodeOptions options;
  options.cancel = cancel;
  const json stored = json::parse(options_json.empty() ? "{}" : options_json, nullptr, false);
  if (stored.is_object() && stored.contains("seed") && stored["seed"].is_number_unsigned()) {
    options.seed = stored["seed"].get<std::uint64_t>();
  }
  const Result<EpisodeRecording> run = RunEpisode(*check.scenario, options);
  if (!run) return run.error();
  const EpisodeRecording& recording = *run;
  Replay out;
  out.seed = recording.seed;
  for (const VehicleRecording& v : recording.vehicles) {
    out.vehicles.push_back(Downsample(v, max_points));
    if (out.vehicles.size() <= kMaxFlightLogVehicles) {
      out.vehicles.back().flight_log = std::make_shared<const estimation::FlightLog>(ToFlightLog(v));
    }
  }
  return out;
}

Replayer::Replayer(boost::asio::io_context& io, JobLimits limits, int cache_jobs)
    : io_(io), limits_(limits), cache_jobs_(std::max(1, cache_jobs)), thread_([this] { Loop(); }) {}

Replayer::~Replayer() { Stop(); }

void Replayer::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cancel_ = true;
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void Replayer::Get(const std::string& job_id, const std::string& yaml, const std::string& options, Done done) {
  for (auto it = cache_.begin(); it != cache_.end(); ++it) {
    if (it->first == job_id) {
      cache_.splice(cache_.begin(), cache_, it);
      done(cache_.front().second, "");
      return;
    }
  }
  auto& waiters = waiting_[job_id];
  waiters.push_back(std::move(done));
  if (waiters.size() > 1) return;  // already on its way
  {
    std::lock_guard<std::mutex> lock(mutex_);
    tasks_.push_back(Task{job_id, yaml, options});
  }
  cv_.notify_one();
}

void Replayer::Loop() {
  for (;;) {
    Task task;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return stop_ || !tasks_.empty(); });
      if (stop_) return;
      task = std::move(tasks_.front());
      tasks_.pop_front();
    }
    std::shared_ptr<const Replay> replay;
    std::string error;
    Result<Replay> done = ReplayJob(task.yaml, task.options, limits_, 800, &cancel_);
    if (done) {
      replay = std::make_shared<const Replay>(std::move(done).value());
    } else {
      error = done.error().message;
    }
    if (cancel_) return;
    boost::asio::post(io_, [this, id = task.job_id, replay, error] { OnDone(id, replay, error); });
  }
}

void Replayer::OnDone(const std::string& job_id, std::shared_ptr<const Replay> replay, const std::string& error) {
  if (replay) {
    cache_.emplace_front(job_id, replay);
    while (static_cast<int>(cache_.size()) > cache_jobs_) cache_.pop_back();
  }
  auto node = waiting_.extract(job_id);
  if (node.empty()) return;
  for (auto& done : node.mapped()) done(replay, error);
}

}  // namespace servobench::server::http
