// Requests other than submit (service_impl.h): status, result, list,
// cancel, and the remote controllers' attach and command.
#include "service_impl.h"
#include "session.h"

namespace servobench::server {

void Service::Impl::ConnectController(const std::shared_ptr<Job>& job, const std::shared_ptr<Session>& s,
                                      const json& event_id) {
  job->controller_session_id = s->id();
  job->controller = s;
  job->controller_request_id = event_id;
  s->controlled().insert(job->id);
  std::weak_ptr<Session> weak = s;
  job->link->Connect(
      [this, weak](std::string line) {
        asio::post(io_, [weak, line = std::move(line)]() mutable {
          if (auto session = weak.lock()) session->SendLine(std::move(line));
        });
      },
      event_id);
  StartRemoteJob(job);
}

void Service::Impl::StartRemoteJob(const std::shared_ptr<Job>& job) {
  if (!job->controller_session_id) {
    // Nobody to drive it (a detached job whose submitter left before it was
    // stored): the lockstep fails at its first tick.
    job->link->Connect([](std::string) {}, nullptr);
    job->link->Fail(RemoteControllers::Failure::kDisconnected, "the controller connection closed");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  job->taken = true;
  const std::string id = job->id;
  remote_threads_[id] = std::thread([this, job, id] {
    RunJob(job);
    // Joined on the I/O thread (in Run() when the loop has stopped).
    asio::post(io_, [this, id] {
      std::thread t;
      {
        std::lock_guard<std::mutex> inner(mutex_);
        auto it = remote_threads_.find(id);
        if (it == remote_threads_.end()) return;
        t = std::move(it->second);
        remote_threads_.erase(it);
      }
      t.join();
    });
  });
}

std::shared_ptr<Job> Service::Impl::FindActive(const std::string& job_id, const char* field,
                                               const std::shared_ptr<Session>& s, const json& id) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto a = active_.find(job_id);
    if (a != active_.end()) return a->second;
  }
  const auto record = store_->Get(job_id);
  if (!record) {
    s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, std::string(field) + ": no job '" + job_id + "'"));
  } else {
    s->Send(proto::Error(id, proto::ErrorCode::kBadField,
                         std::string(field) + ": job '" + job_id + "' has ended (" + std::string(ToString(record->state)) +
                             ")"));
  }
  return nullptr;
}

void Service::Impl::HandleAttach(const std::shared_ptr<Session>& s, const json& id, const std::string& job_id) {
  const std::shared_ptr<Job> job = FindActive(job_id, "attach.job_id", s, id);
  if (!job) return;
  std::string refused;
  if (!job->remote) {
    refused = "job '" + job_id + "' has no remote vehicles (controller type remote)";
  } else if (job->options.controller != proto::ControllerMode::kAttach) {
    refused = "job '" + job_id + "' is driven by its submitting connection (options.controller \"submitter\")";
  } else if (job->controller_session_id != 0) {
    refused = "job '" + job_id + "' already has a controller connection";
  }
  if (!refused.empty()) {
    s->Send(proto::Error(id, proto::ErrorCode::kBadField, "attach.job_id: " + refused));
    return;
  }
  s->Send(proto::AttachedReply(id, job_id));
  ConnectController(job, s, id);
}

void Service::Impl::HandleCommand(const std::shared_ptr<Session>& s, const json& id, proto::CommandRequest command) {
  const std::shared_ptr<Job> job = FindActive(command.job_id, "command.job_id", s, id);
  if (!job) return;
  if (!job->remote || job->controller_session_id != s->id()) {
    s->Send(proto::Error(id, proto::ErrorCode::kBadField,
                         "command.job_id: this connection is not the controller connection of job '" + command.job_id +
                             "'"));
    return;
  }
  if (const Status delivered = job->link->Deliver(std::move(command)); !delivered) {
    s->Send(proto::Error(id, proto::ErrorCode::kBadField, delivered.error().message));
  }
}

void Service::Impl::OnBadCommand(const std::shared_ptr<Session>& s, const proto::RequestError& error) {
  // The job named by the line, else every job this connection drives.
  std::vector<std::shared_ptr<Job>> jobs;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& jid : s->controlled()) {
      if (error.job_id && *error.job_id != jid) continue;
      auto a = active_.find(jid);
      if (a != active_.end() && a->second->link) jobs.push_back(a->second);
    }
  }
  for (const auto& job : jobs) job->link->Fail(RemoteControllers::Failure::kError, error.message);
}

void Service::Impl::OnRequest(const std::shared_ptr<Session>& s, proto::Request request) {
  const json& id = request.id;
  if (auto* hello = std::get_if<proto::Hello>(&request.body)) {
    // Version and token (compared in constant time); a bad token ends the connection.
    if (auto refused = proto::CheckHello(id, *hello, options_.token)) {
      if (proto::ClosesConnection(refused->code)) {
        s->SendAndClose(proto::Error(*refused));
      } else {
        s->Send(proto::Error(*refused));
      }
      return;
    }
    s->set_authorized();
    s->Send(proto::HelloReply(id, kSoftwareVersion));
    return;
  }
  if (!s->authorized()) {
    s->SendAndClose(proto::Error(id, proto::ErrorCode::kUnauthorized, "the first request must be hello with the token"));
    return;
  }
  if (stopping_) {
    s->Send(proto::Error(id, proto::ErrorCode::kShuttingDown, "the server is shutting down"));
    return;
  }
  if (auto* submit = std::get_if<proto::Submit>(&request.body)) {
    HandleSubmit(s, id, std::move(*submit));
  } else if (auto* cancel = std::get_if<proto::CancelRequest>(&request.body)) {
    HandleCancel(s, id, cancel->job_id);
  } else if (auto* status = std::get_if<proto::StatusRequest>(&request.body)) {
    HandleStatus(s, id, *status);
  } else if (auto* result = std::get_if<proto::ResultRequest>(&request.body)) {
    HandleResult(s, id, result->job_id);
  } else if (auto* list = std::get_if<proto::ListRequest>(&request.body)) {
    HandleList(s, id, list->limit);
  } else if (auto* attach = std::get_if<proto::AttachRequest>(&request.body)) {
    HandleAttach(s, id, attach->job_id);
  } else if (auto* command = std::get_if<proto::CommandRequest>(&request.body)) {
    HandleCommand(s, id, std::move(*command));
  } else if (auto* resubmit = std::get_if<proto::ResubmitRequest>(&request.body)) {
    HandleResubmit(s, id, *resubmit);
  }
}

void Service::Impl::HandleStatus(const std::shared_ptr<Session>& s, const json& id,
                                 const proto::StatusRequest& status) {
  json jobs = json::array();
  if (status.job_id) {
    json one = JobStatus(*status.job_id);
    if (one.is_null()) {
      s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, "status.job_id: no job '" + *status.job_id + "'"));
      return;
    }
    jobs.push_back(one);
  } else {
    for (const auto& jid : s->jobs()) {
      json one = JobStatus(jid);
      if (!one.is_null()) jobs.push_back(one);
    }
  }
  s->Send(proto::StatusReply(id, jobs));
}

void Service::Impl::HandleResult(const std::shared_ptr<Session>& s, const json& id, const std::string& job_id) {
  const auto record = store_->Get(job_id);
  if (!record) {
    s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, "result.job_id: no job '" + job_id + "'"));
    return;
  }
  json metrics = nullptr;
  if (!record->metrics_json.empty()) metrics = json::parse(record->metrics_json, nullptr, false);
  json reply = proto::ResultReply(id, record->job_id, ToString(record->state), metrics);
  if (!record->error.empty()) reply["error"] = record->error;
  s->Send(reply);
}

void Service::Impl::HandleList(const std::shared_ptr<Session>& s, const json& id, int limit) {
  json jobs = json::array();
  for (const auto& r : store_->List(limit)) {
    jobs.push_back({{"job_id", r.job_id},
                    {"kind", r.kind},
                    {"state", ToString(r.state)},
                    {"scenario", r.scenario_name},
                    {"scenario_hash", r.scenario_hash},
                    {"submitted_unix_ms", r.submitted_unix_ms},
                    {"finished_unix_ms", r.finished_unix_ms}});
  }
  s->Send(proto::ListReply(id, jobs));
}

void Service::Impl::HandleCancel(const std::shared_ptr<Session>& s, const json& id, const std::string& job_id) {
  std::shared_ptr<Job> queued;
  bool running = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto a = active_.find(job_id);
    if (a != active_.end()) {
      if (a->second->taken) {
        a->second->cancel = true;
        if (a->second->link) a->second->link->Wake();
        running = true;
      } else {
        queued = a->second;
        auto& q = queues_[queued->session_id];
        q.erase(std::remove(q.begin(), q.end(), queued), q.end());
        if (q.empty()) queues_.erase(queued->session_id);
        active_.erase(a);
      }
    }
  }
  if (queued) {
    FinishUnrun(job_id, JobState::kCancelled, "cancelled before it ran");
    s->Send(proto::CancelledReply(id, job_id));
    // The submitter's result event, as for a job cancelled while running.
    if (auto owner = queued->session.lock()) owner->Send(proto::ResultReply(queued->request_id, job_id, "cancelled", nullptr));
    return;
  }
  if (running) {
    s->Send(proto::CancelledReply(id, job_id));  // its result event follows when the worker stops
    return;
  }
  const auto record = store_->Get(job_id);
  if (!record) {
    s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, "cancel.job_id: no job '" + job_id + "'"));
    return;
  }
  s->Send(proto::Error(id, proto::ErrorCode::kBadField,
                       "cancel.job_id: job '" + job_id + "' already ended (" + std::string(ToString(record->state)) + ")"));
}

json Service::Impl::JobStatus(const std::string& job_id) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto a = active_.find(job_id);
    if (a != active_.end()) {
      const Job& j = *a->second;
      return {{"job_id", j.id},
              {"state", j.running ? "running" : "queued"},
              {"done", j.done_ticks.load()},
              {"total", j.total_ticks},
              {"unit", j.montecarlo ? "trials" : "ticks"}};
    }
  }
  const auto record = store_->Get(job_id);
  if (!record) return nullptr;
  return {{"job_id", record->job_id}, {"state", ToString(record->state)}, {"error", record->error}};
}

void Service::Impl::FinishUnrun(const std::string& job_id, JobState state, const std::string& why) {
  static_cast<void>(store_->Finish(job_id, state, "", why, NowUnixMs()));
}

}  // namespace servobench::server
