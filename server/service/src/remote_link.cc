#include "remote_link.h"

#include <utility>

namespace servobench::server {

RemoteLink::RemoteLink(std::string job_id, std::chrono::milliseconds timeout, const std::atomic<bool>* cancel)
    : job_id_(std::move(job_id)), timeout_(timeout), cancel_(cancel) {}

void RemoteLink::Connect(Send send, const nlohmann::json& event_id) {
  writer_.emplace(event_id, job_id_);
  send_ = std::move(send);
}

void RemoteLink::BeginEpisode(std::int64_t trial, std::optional<int> variant) {
  trial_ = trial;
  variant_ = variant;
}

Status RemoteLink::Start(std::span<const Vehicle> vehicles) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (failure_) return *failure_;
  }
  start_.clear();
  for (const Vehicle& v : vehicles) start_.push_back({v.index, v.name, v.level, v.setup});
  line_.clear();
  writer_->ControllerStart(line_, trial_, variant_, start_);
  send_(line_);
  return {};
}

Status RemoteLink::Exchange(std::span<const Vehicle> vehicles,
                            std::span<const controllers::Observation* const> observations,
                            std::span<controllers::Command> commands) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (failure_) return *failure_;
  }
  const std::int64_t tick = observations.empty() ? 0 : observations.front()->tick;
  indices_.clear();
  for (const Vehicle& v : vehicles) indices_.push_back(v.index);
  line_.clear();
  writer_->Observe(line_, trial_, tick, observations.empty() ? 0.0 : observations.front()->time_s, indices_,
                   observations);
  std::unique_lock<std::mutex> lock(mutex_);
  waiting_ = true;
  answered_ = false;
  tick_ = tick;
  expected_ = vehicles.size();
  send_(line_);  // a copy: line_ keeps its capacity for the next tick
  const auto deadline = std::chrono::steady_clock::now() + timeout_;
  const bool done = cv_.wait_until(lock, deadline, [this] {
    return answered_ || failure_.has_value() || (cancel_ != nullptr && cancel_->load());
  });
  waiting_ = false;
  if (!done && !failure_) {
    failure_ = Error("no command within " + std::to_string(timeout_.count()) + " ms (--controller-timeout-ms)",
                     Failure::kTimeout);
  }
  if (failure_) return *failure_;
  if (!answered_) return Error("the job was cancelled", Failure::kDisconnected);  // the runner stops on the flag
  for (std::size_t i = 0; i < commands.size(); ++i) {
    commands[i].level = vehicles[i].level;
    commands[i].value = Eigen::Vector4d(reply_[i][0], reply_[i][1], reply_[i][2], reply_[i][3]);
  }
  return {};
}

Status RemoteLink::Deliver(protocol::CommandRequest command) {
  std::string error;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (failure_) return Error("command: the lockstep of job '" + job_id_ + "' has ended: " + failure_->message);
    if (!waiting_ || answered_) {
      error = "command.tick: no observe of job '" + job_id_ + "' is waiting for a command (tick " +
              std::to_string(tick_) + " was answered), got tick " + std::to_string(command.tick);
    } else if (command.trial != trial_) {
      error = "command.trial: expected " + std::to_string(trial_) + " (the observe's), got " +
              std::to_string(command.trial);
    } else if (command.tick != tick_) {
      error = "command.tick: expected " + std::to_string(tick_) + " (the observe's), got " +
              std::to_string(command.tick);
    } else if (command.commands.size() != expected_) {
      error = "command.commands: expected " + std::to_string(expected_) +
              (expected_ == 1 ? " command" : " commands") + " (one per vehicle of the observe, in its order), got " +
              std::to_string(command.commands.size());
    } else {
      reply_.swap(command.commands);
      answered_ = true;
    }
    if (!error.empty()) failure_ = Error(error, Failure::kError);
  }
  cv_.notify_one();
  if (error.empty()) return {};
  return Error(error);
}

void RemoteLink::Fail(Failure code, const std::string& message) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (failure_) return;
    failure_ = Error(message, code);
  }
  cv_.notify_one();
}

void RemoteLink::Wake() {
  { std::lock_guard<std::mutex> lock(mutex_); }
  cv_.notify_one();
}

}  // namespace servobench::server
