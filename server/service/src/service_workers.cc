// The worker pool (service_impl.h): takes jobs off the per-connection
// queues in turn and runs them.
#include "service_impl.h"
#include "session.h"

namespace servobench::server {

std::shared_ptr<Job> Service::Impl::NextJob() {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait(lock, [this] { return workers_stop_ || !queues_.empty(); });
  if (workers_stop_) return nullptr;
  // Round-robin over connections: the first session after the last served one.
  auto it = queues_.upper_bound(last_served_session_);
  if (it == queues_.end()) it = queues_.begin();
  std::shared_ptr<Job> job = it->second.front();
  it->second.pop_front();
  last_served_session_ = it->first;
  if (it->second.empty()) queues_.erase(it);
  job->taken = true;  // reported running once the store says so (RunJob)
  return job;
}

void Service::Impl::WorkerLoop() {
  while (auto job = NextJob()) RunJob(job);
}

void Service::Impl::RunJob(const std::shared_ptr<Job>& job) {
  if (options_.before_job) options_.before_job(job->id);
  // The store first, then memory: a job is reported running only once its
  // row says so, and a job the store cannot mark running is not run (its
  // attempt could not be counted if the server died during it).
  JobOutcome outcome;
  if (Status marked = store_->MarkRunning(job->id, NowUnixMs()); !marked) {
    outcome.state = JobState::kFailed;
    outcome.error_text = "not run: the result store could not mark it running (" + marked.error().message + ")";
  } else {
    job->running = true;
    outcome = Execute(job);
    if (job->shutdown && Resumable(*job) && store_->Requeue(job->id)) return;  // runs again after the restart
  }
  auto& [metrics, state, error_text] = outcome;
  // Stored (and committed) before it is announced.
  if (Status stored = store_->Finish(job->id, state, state == JobState::kFinished ? metrics.dump() : "", error_text,
                                     NowUnixMs());
      !stored) {
    state = JobState::kFailed;
    error_text = "the result could not be stored: " + stored.error().message;
  }
  json reply = proto::ResultReply(job->request_id, job->id, ToString(state), state == JobState::kFinished ? metrics : json());
  if (!error_text.empty()) reply["error"] = error_text;
  // The job stays active until its result is on its way, in the same I/O
  // handler: a connection waiting for it is never idle in between (the idle
  // timer could otherwise close it after the job ended and before the result
  // was sent). A cancel or status in that instant still sees the job
  // running; the result event that follows is what counts.
  asio::post(io_, [this, job, reply = std::move(reply)] {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      active_.erase(job->id);
    }
    if (auto s = job->session.lock()) s->Send(reply);
    // An attached controller connection learns the end of its job too (with the attach's id).
    if (job->remote && job->controller_session_id != 0 && job->controller_session_id != job->session_id) {
      if (auto c = job->controller.lock()) {
        json copy = reply;
        copy["id"] = job->controller_request_id;
        c->Send(copy);
      }
    }
  });
}

Service::Impl::JobOutcome Service::Impl::Execute(const std::shared_ptr<Job>& job) {
  JobOutcome out;
  try {
    bool cancelled = false;
    if (job->montecarlo) {
      const McRunResult r = RunMonteCarloJob(job);
      out.metrics = ToJson(r.summary);
      cancelled = r.cancelled;
    } else {
      Result<json> metrics = RunToMetrics(job->scenario, EpisodeOptionsFor(job), &cancelled);
      if (!metrics) {
        out.state = JobState::kFailed;
        out.error_text = metrics.error().message;
        return out;
      }
      out.metrics = std::move(metrics).value();
    }
    if (cancelled) {
      out.state = job->shutdown ? JobState::kInterrupted : JobState::kCancelled;
      out.error_text = job->shutdown ? "server shut down while the job ran" : "cancelled while running";
    }
  } catch (const std::exception& e) {  // not bad input (that is RunToMetrics' Error): e.g. out of memory
    out.state = JobState::kFailed;
    out.error_text = e.what();
  }
  return out;
}

EpisodeOptions Service::Impl::EpisodeOptionsFor(const std::shared_ptr<Job>& job) {
  EpisodeOptions episode;
  episode.threads = 1;  // parallelism is across jobs
  episode.seed = job->options.seed;
  episode.cancel = &job->cancel;
  if (job->link) {
    job->link->BeginEpisode(0, std::nullopt);
    episode.remote = job->link.get();
  }
  const double h = job->scenario.world.control_period_s;
  episode.progress = [this, job, h](double done_s, double total_s) {
    job->done_ticks = std::llround(done_s / h);
    const std::int64_t done = job->done_ticks;
    const std::int64_t total = std::llround(total_s / h);
    asio::post(io_, [job, done, total] {
      if (auto s = job->session.lock()) s->Send(proto::Progress(job->request_id, job->id, done, total, "ticks"));
    });
  };
  return episode;
}

// Monte Carlo: the trials on this worker alone (parallelism is across jobs), progress in trials.
McRunResult Service::Impl::RunMonteCarloJob(const std::shared_ptr<Job>& job) {
  McRunOptions mc;
  mc.jobs = 1;
  mc.cancel = &job->cancel;
  if (job->link) {
    RemoteLink* link = job->link.get();
    mc.remote = [link](int trial, int variant) -> RemoteControllers* {
      link->BeginEpisode(trial, variant);
      return link;
    };
  }
  mc.progress = [this, job](int done, int total, int) {
    job->done_ticks = done;
    asio::post(io_, [job, done, total] {
      if (auto s = job->session.lock()) s->Send(proto::Progress(job->request_id, job->id, done, total, "trials"));
    });
  };
  return RunMonteCarlo(*job->montecarlo, job->base_yaml, job->scenario.name, mc);
}

}  // namespace servobench::server
