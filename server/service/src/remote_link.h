// The lockstep between a remote job's episode thread and its controller
// connection (server/PROTOCOL.md, "Remote controllers"): the
// RemoteControllers of episode.h, implemented over the service's I/O thread.
//
// Per tick the episode thread writes the observe line (lockstep.h), hands it
// to `send` (which posts it to the I/O thread) and waits for the command;
// the I/O thread hands the parsed command in with Deliver. The wait ends
// with the command, a failure (Fail: a malformed command, the connection
// closed), the job's cancel flag (Wake) or the per-tick timeout.
// A failure is sticky: every later Start or Exchange returns it at once, so
// the remaining trials of a Monte Carlo job end at their first tick with the
// same status instead of waiting for a client that is gone.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "servobench/server/engine/episode.h"
#include "servobench/server/lockstep/lockstep.h"
#include "servobench/server/protocol/protocol.h"

namespace servobench::server {

class RemoteLink final : public RemoteControllers {
 public:
  using Send = std::function<void(std::string line)>;
  RemoteLink(std::string job_id, std::chrono::milliseconds timeout, const std::atomic<bool>* cancel);

  // The controller connection: its events carry `event_id` (the submit's or
  // the attach's id). Before the episode thread starts.
  void Connect(Send send, const nlohmann::json& event_id);
  // Before each episode: its trial (and Monte Carlo variant).
  void BeginEpisode(std::int64_t trial, std::optional<int> variant);

  Status Start(std::span<const Vehicle> vehicles) override;
  Status Exchange(std::span<const Vehicle> vehicles, std::span<const controllers::Observation* const> observations,
                  std::span<controllers::Command> commands) override;

  // I/O thread: a well-formed command of the controller connection. Fails
  // with the error to send back when it does not fit the observe it answers
  // (trial, tick, count, or no observe waiting); the lockstep then fails
  // with controller_error and that message.
  Status Deliver(protocol::CommandRequest command);
  // Any thread: ends the lockstep with `code` (first failure wins).
  void Fail(Failure code, const std::string& message);
  // Any thread: the cancel flag was set; a waiting Exchange returns.
  void Wake();

 private:
  std::string job_id_;
  std::chrono::milliseconds timeout_;
  const std::atomic<bool>* cancel_;
  std::optional<lockstep::EventWriter> writer_;
  Send send_;
  std::int64_t trial_ = 0;
  std::optional<int> variant_;
  std::string line_;                              // the event being written (its capacity is kept)
  std::vector<lockstep::StartVehicle> start_;
  std::vector<int> indices_;

  std::mutex mutex_;
  std::condition_variable cv_;
  bool waiting_ = false;                          // an observe is out, its command not in
  std::int64_t tick_ = -1;                        // of that observe
  std::size_t expected_ = 0;                      // vehicles in it
  bool answered_ = false;
  std::vector<std::array<double, 4>> reply_;
  std::optional<Error> failure_;
};

}  // namespace servobench::server
