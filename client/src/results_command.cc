// `servobench status`, `cancel`, `result` and `results`: questions about
// jobs a server holds, and the comparison of two stored results.
#include "servobench/client/remote.h"

#include <cmath>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "remote_internal.h"
#include "servobench/client/run_command.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/report/tables.h"

namespace servobench::client {

using nlohmann::json;
using internal::Answer;
using internal::Ask;
using internal::PrintStoredResult;
using internal::IsMonteCarloSummary;
using internal::PrintMonteCarloSummary;

bool internal::IsMonteCarloSummary(const json& metrics) { return metrics.contains("per_variant"); }

void internal::PrintMonteCarloSummary(const json& metrics) {
  for (const auto& v : metrics.value("per_variant", json::array())) {
    const json ci = v.value("success_ci95", json::array());
    std::printf("%-16s success %d / %d (95%% CI %.3f-%.3f)\n", v.value("name", "").c_str(), v.value("successes", 0),
                v.value("trials", 0), ci.size() == 2 && ci[0].is_number() ? ci[0].get<double>() : 0.0,
                ci.size() == 2 && ci[1].is_number() ? ci[1].get<double>() : 0.0);
  }
}

void internal::PrintStoredResult(const json& metrics) {
  if (IsMonteCarloSummary(metrics)) {
    PrintMonteCarloSummary(metrics);
  } else {
    std::printf("%s", servobench::server::FormatTable(servobench::server::MetricsFromJson(metrics)).c_str());
  }
}

int StatusCommand(const JobCommandOptions& options) {
  auto c = internal::Connect(options.server, options.token);
  if (!c) return 3;
  const Answer answer = Ask(*c, {{"type", "status"}, {"id", 1}, {"job_id", options.job_id}});
  if (!answer.reply) return answer.exit_status;
  const std::optional<json>& reply = answer.reply;
  for (const auto& j : reply->value("jobs", json::array())) {
    std::printf("%s  %s", j.value("job_id", "").c_str(), j.value("state", "").c_str());
    if (j.contains("done") && j.contains("total")) {
      std::printf("  %lld / %lld %s", static_cast<long long>(j.value("done", 0LL)),
                  static_cast<long long>(j.value("total", 0LL)), j.value("unit", "").c_str());
    }
    if (!j.value("error", std::string()).empty()) std::printf("  (%s)", j.value("error", std::string()).c_str());
    std::printf("\n");
  }
  return 0;
}

int CancelCommand(const JobCommandOptions& options) {
  auto c = internal::Connect(options.server, options.token);
  if (!c) return 3;
  if (const Answer answer = Ask(*c, {{"type", "cancel"}, {"id", 1}, {"job_id", options.job_id}}); !answer.reply) {
    return answer.exit_status;
  }
  std::printf("cancelled %s\n", options.job_id.c_str());
  return 0;
}

int ResultCommand(const JobCommandOptions& options) {
  auto c = internal::Connect(options.server, options.token);
  if (!c) return 3;
  const Answer answer = Ask(*c, {{"type", "result"}, {"id", 1}, {"job_id", options.job_id}});
  if (!answer.reply) return answer.exit_status;
  const std::optional<json>& reply = answer.reply;
  const std::string state = reply->value("state", "");
  if (state != "finished") {
    std::printf("job %s: %s%s%s\n", options.job_id.c_str(), state.c_str(), reply->contains("error") ? ": " : "",
                reply->value("error", std::string()).c_str());
    return state == "queued" || state == "running" ? 0 : 1;
  }
  PrintStoredResult((*reply)["metrics"]);
  if (!options.json.empty() && !WriteJsonFile(options.json, (*reply)["metrics"])) return 1;
  return 0;
}

namespace {

int ResubmitJob(RemoteConnection& c, const ResultsCommandOptions& options) {
  SubmitCommandOptions follow;
  follow.server = options.server;
  follow.detach = options.detach;
  follow.quiet = options.quiet;
  follow.json = options.json;
  json request = {{"type", "resubmit"}, {"id", "resubmit"}, {"job_id", options.job_ids.at(0)}};
  if (options.detach) request["options"] = {{"detach", true}};
  return internal::SubmitAndFollow(c, follow, request);
}

int ListJobs(RemoteConnection& c, const ResultsCommandOptions& options) {
  const Answer answer = Ask(c, {{"type", "list"}, {"id", 1}, {"limit", options.limit}});
  if (!answer.reply) return answer.exit_status;
  std::printf("%-24s %-12s %-22s %s\n", "job", "state", "scenario", "scenario sha256");
  for (const auto& j : answer.reply->value("jobs", json::array())) {
    std::printf("%-24s %-12s %-22s %.16s\n", j.value("job_id", "").c_str(), j.value("state", "").c_str(),
                j.value("scenario", "").c_str(), j.value("scenario_hash", "").c_str());
  }
  return 0;
}

// The stored metrics of finished jobs, in the order asked; an exit status
// (after printing why) when one cannot be had.
struct FetchedResults {
  std::vector<json> stored;
  int exit_status = 0;
};

FetchedResults FetchFinished(RemoteConnection& c, const std::vector<std::string>& job_ids) {
  FetchedResults out;
  for (const auto& id : job_ids) {
    const Answer answer = Ask(c, {{"type", "result"}, {"id", id}, {"job_id", id}});
    if (!answer.reply) return {{}, answer.exit_status};
    if (answer.reply->value("state", "") != "finished") {
      std::fprintf(stderr, "error: job %s is %s, not finished\n", id.c_str(), answer.reply->value("state", "").c_str());
      return {{}, 1};
    }
    out.stored.push_back((*answer.reply)["metrics"]);
  }
  return out;
}

const servobench::server::VehicleMetrics* FindVehicle(const servobench::server::RunMetrics& run,
                                                      const std::string& name) {
  for (const auto& v : run.vehicles) {
    if (v.name == name) return &v;
  }
  return nullptr;
}

void PrintVehicleComparison(const servobench::server::VehicleMetrics& va,
                            const servobench::server::VehicleMetrics& vb) {
  auto settle = [](const std::optional<double>& t) { return t ? *t : std::nan(""); };
  for (std::size_t s = 0; s < va.segments.size() && s < vb.segments.size(); ++s) {
    const auto& sa = va.segments[s];
    const auto& sb = vb.segments[s];
    std::printf("%-12s %-14s %-14s %-14s %10.2f %10.2f %10.3g %10.3g %10.2f %10.2f\n", va.name.c_str(),
                sa.name.c_str(), sa.status.c_str(), sb.status.c_str(), settle(sa.settle_time_s),
                settle(sb.settle_time_s), sa.steady_state_px, sb.steady_state_px, sa.max_tilt_deg, sb.max_tilt_deg);
  }
  std::printf("%-12s solver p50 %.2f -> %.2f us, p99 %.2f -> %.2f us, fallbacks %lld -> %lld\n", va.name.c_str(),
              va.solver.solve_us.p50, vb.solver.solve_us.p50, va.solver.solve_us.p99, vb.solver.solve_us.p99,
              static_cast<long long>(va.solver.fallbacks), static_cast<long long>(vb.solver.fallbacks));
}

// The same vehicles and segments of two runs side by side, A then B.
void PrintRunComparison(const std::vector<std::string>& job_ids, const servobench::server::RunMetrics& a,
                        const servobench::server::RunMetrics& b) {
  std::printf("compare %s (A, %s) with %s (B, %s)\n", job_ids[0].c_str(), a.scenario.c_str(), job_ids[1].c_str(),
              b.scenario.c_str());
  std::printf("%-12s %-14s %-14s %-14s %10s %10s %10s %10s %10s %10s\n", "vehicle", "segment", "status A", "status B",
              "settle A", "settle B", "steady A", "steady B", "tilt A", "tilt B");
  for (const auto& va : a.vehicles) {
    const servobench::server::VehicleMetrics* vb = FindVehicle(b, va.name);
    if (vb == nullptr) {
      std::printf("%-12s only in A\n", va.name.c_str());
      continue;
    }
    PrintVehicleComparison(va, *vb);
  }
  for (const auto& vb : b.vehicles) {
    if (FindVehicle(a, vb.name) == nullptr) std::printf("%-12s only in B\n", vb.name.c_str());
  }
}

int CompareResults(const ResultsCommandOptions& options, const std::vector<json>& stored) {
  const bool a_is_mc = IsMonteCarloSummary(stored.at(0));
  const bool b_is_mc = IsMonteCarloSummary(stored.at(1));
  if (a_is_mc != b_is_mc) {
    std::fprintf(stderr, "error: cannot compare a Monte Carlo summary with a run\n");
    return 2;
  }
  if (a_is_mc) {
    for (std::size_t i = 0; i < 2; ++i) {
      std::printf("%s (%s):\n", i == 0 ? "A" : "B", options.job_ids[i].c_str());
      PrintMonteCarloSummary(stored[i]);
    }
    return 0;
  }
  PrintRunComparison(options.job_ids, servobench::server::MetricsFromJson(stored[0]),
                     servobench::server::MetricsFromJson(stored[1]));
  return 0;
}

}  // namespace

int ResultsCommand(const ResultsCommandOptions& options) {
  auto c = internal::Connect(options.server, options.token);
  if (!c) return 3;
  if (options.action == "resubmit") return ResubmitJob(*c, options);
  if (options.action == "list") return ListJobs(*c, options);
  const FetchedResults fetched = FetchFinished(*c, options.job_ids);
  if (fetched.stored.empty()) return fetched.exit_status;
  if (options.action == "show") {
    PrintStoredResult(fetched.stored.at(0));
    return 0;
  }
  return CompareResults(options, fetched.stored);
}

}  // namespace servobench::client
