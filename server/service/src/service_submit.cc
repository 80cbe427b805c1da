// Submit and resubmit (service_impl.h): the check thread, the group commit
// and the requeue of stored jobs on a resumed start.
#include "service_impl.h"
#include "session.h"

namespace servobench::server {

void Service::Impl::StopStoreThread() {
  {
    std::lock_guard<std::mutex> lock(insert_mutex_);
    inserts_stop_ = true;
  }
  insert_cv_.notify_all();
  if (store_thread_.joinable()) store_thread_.join();
}

void Service::Impl::StopCheckThread() {
  {
    std::lock_guard<std::mutex> lock(check_mutex_);
    checks_stop_ = true;
  }
  check_cv_.notify_all();
  if (check_thread_.joinable()) check_thread_.join();
}

void Service::Impl::CheckLoop() {
  for (;;) {
    auto item = std::make_shared<PendingCheck>();
    {
      std::unique_lock<std::mutex> lock(check_mutex_);
      check_cv_.wait(lock, [this] { return checks_stop_ || !checks_.empty(); });
      if (checks_stop_) return;  // what is left belongs to connections being closed
      *item = std::move(checks_.front());
      checks_.pop_front();
    }
    if (options_.before_check) options_.before_check();
    auto checked = std::make_shared<CheckedSubmit>(Check(*item));
    asio::post(io_, [this, item, checked] { OnChecked(*item, std::move(*checked)); });
  }
}

void Service::Impl::StoreLoop() {
  for (;;) {
    auto batch = std::make_shared<std::vector<PendingInsert>>();
    {
      std::unique_lock<std::mutex> lock(insert_mutex_);
      insert_cv_.wait(lock, [this] { return inserts_stop_ || !inserts_.empty(); });
      if (inserts_.empty()) return;  // stopping, and nothing left to store
      batch->swap(inserts_);
    }
    std::vector<JobRecord> records;
    records.reserve(batch->size());
    for (const auto& item : *batch) records.push_back(item.record);
    auto stored = std::make_shared<std::vector<Status>>(store_->InsertBatch(records));
    asio::post(io_, [this, batch, stored] {
      for (std::size_t i = 0; i < batch->size(); ++i) OnStored((*batch)[i], (*stored)[i]);
    });
  }
}

void Service::Impl::OnStored(PendingInsert& item, const Status& stored) {
  const std::shared_ptr<Session> s = item.session.lock();
  if (s) --s->pending_submits();
  const std::shared_ptr<Job>& job = item.job;
  if (!stored) {
    if (s) {
      s->Send(proto::Error(item.request_id, proto::ErrorCode::kInternal,
                           "submit: cannot store the job: " + stored.error().message));
    }
    return;
  }
  if (stopping_) {
    if (!Resumable(*job)) FinishUnrun(job->id, JobState::kInterrupted, "server shut down before the job ran");
    return;
  }
  if ((!s || s->closed()) && !job->options.detach) {
    FinishUnrun(job->id, JobState::kCancelled, "the client disconnected before the job ran");
    return;
  }
  if (s) s->jobs().insert(job->id);
  if (job->remote) {
    job->link = std::make_unique<RemoteLink>(job->id, std::chrono::milliseconds(options_.controller_timeout_ms),
                                             &job->cancel);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      active_[job->id] = job;  // queued until its controller connection is known
    }
    if (s) s->Send(proto::Accepted(item.request_id, job->id));
    if (job->options.controller == proto::ControllerMode::kSubmitter) {
      if (s && !s->closed()) {
        ConnectController(job, s, item.request_id);
      } else {  // detached, and the submitter is already gone: nobody drives it
        StartRemoteJob(job);
      }
    }
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    queues_[job->session_id].push_back(job);
    active_[job->id] = job;
  }
  if (s) s->Send(proto::Accepted(item.request_id, job->id));
  cv_.notify_one();
}

void Service::Impl::HandleSubmit(const std::shared_ptr<Session>& s, const json& id, proto::Submit submit) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    int mine = 0;
    for (const auto& jid : s->jobs()) mine += active_.count(jid) > 0 ? 1 : 0;
    mine += s->pending_submits();
    if (mine >= options_.max_queued_per_connection) {
      s->Send(proto::Error(id, proto::ErrorCode::kQueueFull,
                           "submit: this connection has " + std::to_string(mine) + " queued or running jobs, the limit is " +
                               std::to_string(options_.max_queued_per_connection)));
      return;
    }
  }
  ++s->pending_submits();
  {
    std::lock_guard<std::mutex> lock(check_mutex_);
    checks_.push_back(PendingCheck{std::move(submit), s, s->id(), s->peer(), id});
  }
  check_cv_.notify_one();
}

namespace {

// The row of a checked submit (job_id and submitted_unix_ms still unset).
JobRecord NewJobRecord(const proto::Submit& submit, const Job& job, const std::string& peer) {
  JobRecord record;
  record.kind = job.montecarlo ? "montecarlo" : "run";
  record.state = JobState::kQueued;
  record.scenario_name = job.scenario.name;
  record.scenario_yaml = submit.scenario_yaml;
  record.scenario_hash = Sha256Hex(submit.scenario_yaml);
  record.software_version = std::string(kSoftwareVersion);
  json options_json = {{"detach", submit.options.detach}};
  if (submit.options.seed) options_json["seed"] = *submit.options.seed;
  if (submit.options.trials) options_json["trials"] = *submit.options.trials;
  if (job.remote) options_json["controller"] = std::string(proto::ToString(submit.options.controller));
  record.options_json = options_json.dump();
  record.client = peer;
  record.detached = submit.options.detach;
  return record;
}

// The submit a stored row came from (the inverse of NewJobRecord): its
// scenario text, kind and options. For a resumed or resubmitted job.
proto::Submit StoredSubmit(const JobRecord& record) {
  proto::Submit submit;
  submit.scenario_yaml = record.scenario_yaml;
  submit.kind = record.kind == "montecarlo" ? proto::JobKind::kMonteCarlo : proto::JobKind::kRun;
  const json stored = json::parse(record.options_json.empty() ? "{}" : record.options_json, nullptr, false);
  if (!stored.is_object()) return submit;
  if (stored.contains("seed") && stored["seed"].is_number_unsigned()) submit.options.seed = stored["seed"].get<std::uint64_t>();
  if (stored.contains("trials") && stored["trials"].is_number_integer()) submit.options.trials = stored["trials"].get<int>();
  if (stored.contains("detach") && stored["detach"].is_boolean()) submit.options.detach = stored["detach"].get<bool>();
  if (stored.value("controller", "") == "attach") {
    submit.options.controller = proto::ControllerMode::kAttach;
    submit.options.controller_given = true;
  }
  return submit;
}

}  // namespace

// A stored job submitted again, by this connection: the same path (checks,
// queue limit, store, `accepted`) as the submit it came from.
void Service::Impl::HandleResubmit(const std::shared_ptr<Session>& s, const json& id,
                                   const proto::ResubmitRequest& resubmit) {
  const auto record = store_->Get(resubmit.job_id);
  if (!record) {
    s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, "resubmit.job_id: no job '" + resubmit.job_id + "'"));
    return;
  }
  proto::Submit submit = StoredSubmit(*record);
  submit.options.detach = resubmit.detach;
  HandleSubmit(s, id, std::move(submit));
}

Service::Impl::CheckedSubmit Service::Impl::Check(const PendingCheck& item) const {
  const proto::Submit& submit = item.submit;
  const json& id = item.request_id;
  CheckedSubmit out;
  std::optional<MonteCarloSpec> montecarlo;
  std::string scenario_yaml = submit.scenario_yaml;
  if (submit.kind == proto::JobKind::kMonteCarlo) {
    if (submit.scenario_yaml.size() > options_.limits.max_scenario_bytes) {
      out.error = proto::Error(id, proto::ErrorCode::kLimitExceeded,
                               "scenario: " + std::to_string(submit.scenario_yaml.size()) + " bytes, the limit is " +
                                   std::to_string(options_.limits.max_scenario_bytes) + " (--max-scenario-bytes)");
      return out;
    }
    MonteCarloLoad mc = ParseMonteCarlo(submit.scenario_yaml);
    if (!mc.spec) {
      out.error = proto::Error(id, proto::ErrorCode::kScenarioInvalid, mc.error);
      return out;
    }
    if (submit.options.trials) mc.spec->trials = *submit.options.trials;
    if (mc.spec->trials > options_.limits.max_trials) {
      out.error = proto::Error(id, proto::ErrorCode::kLimitExceeded,
                               "montecarlo.trials: " + std::to_string(mc.spec->trials) + ", the limit is " +
                                   std::to_string(options_.limits.max_trials) + " (--max-trials)");
      return out;
    }
    montecarlo = std::move(mc.spec);
    scenario_yaml = std::move(mc.base_yaml);  // the limits below apply to the base scenario
  }
  JobCheck check = CheckScenario(scenario_yaml, options_.limits);
  if (!check.scenario) {
    out.error = proto::Error(id,
                             check.error_kind == JobCheckError::kLimitExceeded ? proto::ErrorCode::kLimitExceeded
                                                                               : proto::ErrorCode::kScenarioInvalid,
                             check.error);
    return out;
  }
  const auto has_remote = [](const Scenario& scenario) {
    for (const VehicleSpec& v : scenario.vehicles) {
      if (v.controller.type == controllers::kRemoteControllerType) return true;
    }
    return false;
  };
  bool remote = has_remote(*check.scenario);
  // A Monte Carlo variant may make a vehicle remote (its controller override).
  for (int v = 0; montecarlo && !remote && !montecarlo->variants.empty() && v < montecarlo->VariantCount(); ++v) {
    const Result<TrialScenario> expanded = ExpandTrial(*montecarlo, scenario_yaml, 0, v);
    const ScenarioLoad trial = expanded ? ParseScenario(expanded->yaml) : ScenarioLoad{};
    remote = trial.scenario && has_remote(*trial.scenario);
  }
  if (!remote && submit.options.controller == proto::ControllerMode::kAttach) {
    out.error = proto::Error(id, proto::ErrorCode::kBadField,
                             "submit.options.controller: \"attach\" needs a vehicle with controller type remote; the "
                             "scenario has none");
    return out;
  }
  auto job = std::make_shared<Job>();
  job->remote = remote;
  job->request_id = id;
  job->scenario = std::move(*check.scenario);
  job->options = submit.options;
  job->session_id = item.session_id;
  job->session = item.session;
  job->total_ticks = std::llround(job->scenario.DurationS() / job->scenario.world.control_period_s);
  if (montecarlo) {
    const int variants = std::max<int>(1, static_cast<int>(montecarlo->variants.size()));
    job->total_ticks = static_cast<std::int64_t>(montecarlo->trials) * variants;
    job->base_yaml = scenario_yaml;
    job->montecarlo = std::move(montecarlo);
  }
  out.record = NewJobRecord(submit, *job, item.peer);
  out.job = std::move(job);
  return out;
}

void Service::Impl::OnChecked(const PendingCheck& item, CheckedSubmit checked) {
  const std::shared_ptr<Session> s = item.session.lock();
  const bool gone = !s || s->closed();
  if (!checked.job) {  // refused
    if (s) --s->pending_submits();
    if (!gone && !stopping_) s->Send(checked.error);
    return;
  }
  // Nothing is stored yet: a stopping server (it has closed every
  // connection) drops the submit, and so does a connection that is gone,
  // unless the job was to outlive it (detach), as in OnStored.
  if (stopping_ || (gone && !checked.job->options.detach)) {
    if (s) --s->pending_submits();
    return;
  }
  JobRecord record = std::move(checked.record);
  record.job_id = store_->NextJobId();
  record.submitted_unix_ms = NowUnixMs();
  checked.job->id = record.job_id;
  {
    std::lock_guard<std::mutex> lock(insert_mutex_);
    inserts_.push_back(PendingInsert{std::move(record), checked.job, s, item.request_id});
  }
  insert_cv_.notify_one();  // queued and `accepted` in OnStored, once the row is durable
}

void Service::Impl::RequeueStored() {
  std::map<std::string, std::uint64_t> client_queue;  // fairness between the stored jobs' clients
  for (const JobRecord& record : store_->Queued()) {
    proto::Submit submit = StoredSubmit(record);
    submit.options.detach = true;
    auto& queue = client_queue[record.client];
    if (queue == 0) queue = next_session_id_++;
    CheckedSubmit checked = Check(PendingCheck{std::move(submit), {}, queue, record.client, json(record.job_id)});
    if (!checked.job || checked.job->remote) {
      FinishUnrun(record.job_id, JobState::kInterrupted,
                  checked.job ? "server stopped before the job finished (remote controllers cannot be resumed)"
                              : "cannot resume: " + checked.error.value("message", std::string()));
      continue;
    }
    checked.job->id = record.job_id;
    std::lock_guard<std::mutex> lock(mutex_);
    queues_[queue].push_back(checked.job);
    active_[record.job_id] = checked.job;
  }
}

}  // namespace servobench::server
