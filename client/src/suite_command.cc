#include "servobench/client/suite_command.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "servobench/client/mc_command.h"
#include "servobench/client/plugins.h"
#include "servobench/client/remote.h"
#include "servobench/client/run_command.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/mc_runner.h"
#include "servobench/server/engine/mc_stats.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/scenario/controller_override.h"
#include "servobench/server/scenario/montecarlo.h"
#include "servobench/server/scenario/scenario.h"
#include "servobench/server/scenario/suite.h"
#include "servobench/server/scenario/text_file.h"

namespace servobench::client {
namespace {

using nlohmann::json;
constexpr std::size_t kNoController = static_cast<std::size_t>(-1);  // the "(kinematic)" row

// One (scenario, controller) of the table.
struct SuiteJob {
  std::size_t scenario = 0;                 // index into Suite::scenarios
  std::size_t controller = kNoController;   // index into the controllers; kNoController: "(kinematic)"
  std::string scenario_label;
  std::string controller_label;
  std::filesystem::path file;
  bool montecarlo = false;
  std::optional<int> trials;                // Monte Carlo: what runs (the suite's or --trials; else the scenario's)
  std::optional<server::Scenario> run;      // in-process run
  std::optional<server::MonteCarloSpec> spec;  // in-process Monte Carlo ...
  std::string base_yaml;                    // ... its base scenario (files inlined)
  std::string remote_yaml;                  // --server: the rewritten scenario with its files inlined
  // Outcome.
  std::optional<SuiteCell> cell;
  std::string job_id;
  std::string error;                        // the job did not give a result
};

double JsonNumber(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : SuiteCell::kNaN;
}
int JsonInt(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number_integer() ? it->get<int>() : 0;
}
json NumberOrNull(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

std::string Fixed(double x, int decimals) {
  if (!std::isfinite(x)) return "-";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, x);
  return buffer;
}

// Prepares every (scenario, controller): override, load, check. All errors
// are collected (nothing runs when there is one).
struct Prepared {
  std::vector<SuiteJob> jobs;
  std::vector<std::string> errors;
};

// The job's scenario from its controller-rewritten text: the Monte Carlo
// spec and base, or the run; `kinds` gets its vehicles' kinds. The error is
// the loader's.
Status LoadJob(const std::string& rewritten, const std::filesystem::path& dir, const server::SuiteScenario& entry,
               const SuiteCommandOptions& options, SuiteJob& job, std::vector<server::VehicleKind>& kinds) {
  if (job.montecarlo) {
    server::MonteCarloLoad mc = server::ParseMonteCarlo(rewritten, dir);
    if (!mc.spec) return Error(mc.error);
    const server::ScenarioLoad base = server::ParseScenario(mc.base_yaml);
    // ParseMonteCarlo checked trial 0; the base itself can still differ.
    if (!base.scenario) return Error(base.error);
    job.scenario_label = base.scenario->name;
    for (const auto& v : base.scenario->vehicles) kinds.push_back(v.kind);
    job.trials = options.trials ? options.trials : entry.trials;
    job.spec = std::move(mc.spec);
    job.base_yaml = std::move(mc.base_yaml);
    return {};
  }
  server::ScenarioLoad load = server::ParseScenario(rewritten, dir);
  if (!load.scenario) return Error(load.error);
  job.scenario_label = load.scenario->name;
  for (const auto& v : load.scenario->vehicles) kinds.push_back(v.kind);
  job.run = std::move(load.scenario);
  return {};
}

bool KinematicOnly(const std::vector<server::VehicleKind>& kinds) {
  return std::none_of(kinds.begin(), kinds.end(), [](server::VehicleKind k) { return k == server::VehicleKind::kQuadrotor; });
}

// One scenario of the suite with every controller, into `out`.
void PrepareScenario(const server::Suite& suite, std::size_t si, const std::string& where,
                     const std::vector<server::ControllerChoice>& controllers, const SuiteCommandOptions& options,
                     Prepared& out) {
  const server::SuiteScenario& entry = suite.scenarios[si];
  const Result<std::string> text = server::ReadTextFile(entry.file);
  if (!text) {
    out.errors.push_back(where + ": cannot read '" + entry.file.string() + "': " + text.error().message);
    return;
  }
  const std::filesystem::path dir = entry.file.parent_path();
  for (std::size_t ci = 0; ci < controllers.size(); ++ci) {
    const server::ControllerChoice& controller = controllers[ci];
    const std::string who = "controller " + controller.label + ", scenario " + entry.file.string() + ": ";
    const Result<std::string> rewritten = server::OverrideController(*text, controller, entry.file.stem().string());
    if (!rewritten) {
      out.errors.push_back("scenario " + entry.file.string() + ": " + rewritten.error().message);
      return;
    }
    SuiteJob job;
    job.scenario = si;
    job.controller = ci;
    job.controller_label = controller.label;
    job.file = entry.file;
    job.montecarlo = server::HasMonteCarloSection(*rewritten);
    if (!job.montecarlo && entry.trials) {
      out.errors.push_back(where + ".trials: only for a Monte Carlo scenario (one with a montecarlo: section); " +
                           entry.file.string() + " has none");
      return;
    }
    std::vector<server::VehicleKind> kinds;
    if (const Status loaded = LoadJob(*rewritten, dir, entry, options, job, kinds); !loaded) {
      out.errors.push_back(who + loaded.error().message);
      continue;
    }
    if (!entry.name.empty()) job.scenario_label = entry.name;
    if (!options.server.empty()) {
      const server::InlinedScenario inlined = server::InlineFileReferences(*rewritten, dir);
      if (!inlined.yaml) {
        out.errors.push_back(who + inlined.error);
        continue;
      }
      job.remote_yaml = *inlined.yaml;
    }
    if (KinematicOnly(kinds)) {
      // No controller applies: every controller would fly the same text. Once.
      job.controller = kNoController;
      job.controller_label = kKinematicController;
      out.jobs.push_back(std::move(job));
      return;
    }
    out.jobs.push_back(std::move(job));
  }
}

Prepared Prepare(const server::Suite& suite, const std::filesystem::path& suite_path,
                 const std::vector<server::ControllerChoice>& controllers, const SuiteCommandOptions& options) {
  Prepared out;
  for (std::size_t si = 0; si < suite.scenarios.size(); ++si) {
    const std::string where = suite_path.string() + ": scenarios[" + std::to_string(si) + "]";
    PrepareScenario(suite, si, where, controllers, options, out);
  }
  return out;
}

// Flies one job in-process: the `run` / `mc` code paths. False (and job.error) when it could not run.
bool RunInProcess(SuiteJob& job, const SuiteCommandOptions& options) {
  const bool progress = !options.quiet;
  if (job.montecarlo) {
    server::McRunOptions run;
    run.trials = job.trials;
    run.jobs = options.jobs;
    if (progress) run.progress = McProgressPrinter(std::max<int>(1, static_cast<int>(job.spec->variants.size())));
    const server::McRunResult result = server::RunMonteCarlo(*job.spec, job.base_yaml, job.scenario_label, run);
    job.cell = CellFromMonteCarloJson(server::ToJson(result.summary));
    return true;
  }
  server::EpisodeOptions episode;
  if (progress) episode.progress = RunProgressPrinter(job.scenario_label + " / " + job.controller_label);
  const Result<server::EpisodeRecording> recording = server::RunEpisode(*job.run, episode);
  if (!recording) {
    job.error = recording.error().message;
    return false;
  }
  job.cell = CellFromRun(server::ComputeMetrics(*recording, job.run->metrics));
  return true;
}

int RunAllInProcess(std::vector<SuiteJob>& jobs, const SuiteCommandOptions& options) {
  int rc = 0;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    SuiteJob& job = jobs[i];
    if (!options.quiet) {
      std::fprintf(stderr, "[%zu/%zu] %s / %s%s\n", i + 1, jobs.size(), job.scenario_label.c_str(),
                   job.controller_label.c_str(),
                   job.montecarlo ? (", " + std::to_string(job.trials.value_or(job.spec->trials)) + " trials").c_str()
                                  : "");
    }
    if (!RunInProcess(job, options)) {
      std::fprintf(stderr, "error: controller %s, scenario %s: %s\n", job.controller_label.c_str(),
                   job.file.string().c_str(), job.error.c_str());
      rc = 2;
    }
  }
  return rc;
}

int RunAllRemote(std::vector<SuiteJob>& jobs, const SuiteCommandOptions& options) {
  std::vector<RemoteJobRequest> requests;
  for (const SuiteJob& job : jobs) requests.push_back(RemoteJobRequest{job.remote_yaml, job.montecarlo, job.trials});
  const bool tty = isatty(STDERR_FILENO) != 0;
  std::size_t ended = 0;
  RemoteJobsCallbacks callbacks;
  auto name = [&jobs](std::size_t i) { return jobs[i].scenario_label + " / " + jobs[i].controller_label; };
  if (!options.quiet) {
    callbacks.accepted = [&](std::size_t i, const std::string& id) {
      if (tty) std::fprintf(stderr, "\r\033[K");
      std::fprintf(stderr, "job %s accepted: %s\n", id.c_str(), name(i).c_str());
    };
    if (tty) {
      callbacks.progress = [&](std::size_t i, std::int64_t done, std::int64_t total) {
        std::fprintf(stderr, "\r\033[K  %zu / %zu jobs done; %s: %lld / %lld %s", ended, jobs.size(), name(i).c_str(),
                     static_cast<long long>(done), static_cast<long long>(total), jobs[i].montecarlo ? "trials" : "ticks");
      };
    }
    callbacks.ended = [&](std::size_t i, const RemoteJobOutcome& outcome) {
      ++ended;
      if (tty) std::fprintf(stderr, "\r\033[K");
      std::fprintf(stderr, "[%zu/%zu] %s: %s%s%s\n", ended, jobs.size(), name(i).c_str(), outcome.state.c_str(),
                   outcome.job_id.empty() ? "" : (" (job " + outcome.job_id + ")").c_str(),
                   outcome.error.empty() ? "" : (": " + outcome.error).c_str());
    };
  }
  const Result<RemoteJobsResult> result = RunRemoteJobs(options.server, options.token, requests, callbacks);
  if (!result) {
    if (tty && !options.quiet) std::fprintf(stderr, "\r\033[K");
    std::fprintf(stderr, "error: %s\n", result.error().message.c_str());
    return 3;
  }
  int rc = 0;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    const RemoteJobOutcome& outcome = result->jobs[i];
    SuiteJob& job = jobs[i];
    job.job_id = outcome.job_id;
    if (outcome.state == "finished") {
      job.cell = job.montecarlo ? CellFromMonteCarloJson(outcome.metrics)
                                : CellFromRun(server::MetricsFromJson(outcome.metrics));
      continue;
    }
    job.error = outcome.state + (outcome.error.empty() ? "" : ": " + outcome.error);
    if (outcome.state == "refused") {
      std::fprintf(stderr, "error: controller %s, scenario %s: the server refused it: %s\n", job.controller_label.c_str(),
                   job.file.string().c_str(), outcome.error.c_str());
      rc = std::max(rc, 2);
    } else if (!result->interrupted) {
      rc = std::max(rc, 1);
    }
  }
  return result->interrupted ? 130 : rc;
}

std::string Pad(const std::string& text, std::size_t width, bool right) {
  if (text.size() >= width) return text;
  const std::string fill(width - text.size(), ' ');
  return right ? fill + text : text + fill;
}

std::string FormatTable(const std::string& header, const std::vector<SuiteJob>& jobs, bool remote) {
  std::size_t scenario_w = std::string("scenario").size(), controller_w = std::string("controller").size();
  std::size_t success_w = std::string("success").size();
  std::vector<SuiteCellText> texts;
  for (const SuiteJob& job : jobs) {
    scenario_w = std::max(scenario_w, job.scenario_label.size());
    controller_w = std::max(controller_w, job.controller_label.size());
    texts.push_back(job.cell ? FormatCell(*job.cell) : SuiteCellText{"(" + job.error + ")", "", "", "", ""});
    if (job.cell) success_w = std::max(success_w, texts.back().success.size());
  }
  const std::size_t n = 12;  // the number columns
  std::string out = header + "\n\n";
  out += Pad("scenario", scenario_w, false) + "  " + Pad("controller", controller_w, false) + "  " +
         Pad("success", success_w, false) + "  " + Pad("settle p50", n, true) + "  " + Pad("steady p50", n, true) +
         "  " + Pad("max tilt", n, true) + "  " + Pad("solve p99", n, true) + (remote ? "  job" : "") + "\n";
  out += Pad("", scenario_w, false) + "  " + Pad("", controller_w, false) + "  " + Pad("", success_w, false) + "  " +
         Pad("s", n, true) + "  " + Pad("px", n, true) + "  " + Pad("deg", n, true) + "  " + Pad("us", n, true) + "\n";
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    const SuiteJob& job = jobs[i];
    const SuiteCellText& t = texts[i];
    std::string line = Pad(job.scenario_label, scenario_w, false) + "  " + Pad(job.controller_label, controller_w, false) +
                       "  ";
    if (job.cell) {
      line += Pad(t.success, success_w, false) + "  " + Pad(t.settle, n, true) + "  " + Pad(t.steady, n, true) + "  " +
              Pad(t.tilt, n, true) + "  " + Pad(t.solve, n, true);
    } else {
      line += t.success;
    }
    if (remote) line += "  " + (job.job_id.empty() ? std::string("-") : job.job_id);
    while (!line.empty() && line.back() == ' ') line.pop_back();
    out += line + "\n";
  }
  out += "\nsuccess: converged vehicles / vehicles (run), successful trials / trials [95% Wilson interval] "
         "(Monte Carlo).\n"
         "settle, steady: p50 over the segments (run) or the trials (Monte Carlo) that have a value; max tilt: max "
         "over\nthe vehicles (run), p50 over the trials (Monte Carlo); solve p99: max over the vehicles with a solver "
         "(run),\np50 over the trials (Monte Carlo), \"-\": no solver. Details: docs/suite.md\n";
  std::string notes;
  for (const SuiteJob& job : jobs) {
    if (!job.cell || job.cell->never_settled == 0) continue;
    notes += "  " + job.scenario_label + " / " + job.controller_label + ": " + std::to_string(job.cell->never_settled) +
             " of " + std::to_string(job.cell->never_settled + job.cell->settle_count) +
             (job.cell->montecarlo ? " trials" : " segments") + "\n";
  }
  if (!notes.empty()) out += "never settled (left out of settle p50):\n" + notes;
  return out;
}

json CellJson(const SuiteJob& job) {
  json j = {{"scenario", job.scenario_label},
            {"file", job.file.string()},
            {"kind", job.montecarlo ? "montecarlo" : "run"},
            {"job_id", job.job_id.empty() ? json(nullptr) : json(job.job_id)}};
  if (!job.cell) {
    j["error"] = job.error;
    return j;
  }
  const SuiteCell& c = *job.cell;
  const SuiteCellText t = FormatCell(c);
  j["cells"] = {{"success", t.success},           {"settle_p50_s", t.settle}, {"steady_state_p50_px", t.steady},
                {"max_tilt_deg", t.tilt},         {"solve_p99_us", t.solve}};
  j[c.montecarlo ? "trials" : "vehicles"] = c.count;
  j["successes"] = c.successes;
  j["success_rate"] = c.count > 0 ? json(static_cast<double>(c.successes) / c.count) : json(nullptr);
  j["success_ci95"] = c.montecarlo ? json::array({NumberOrNull(c.ci_low), NumberOrNull(c.ci_high)}) : json(nullptr);
  j["settle_p50_s"] = NumberOrNull(c.settle_p50_s);
  j["settle_count"] = c.settle_count;
  j["never_settled"] = c.never_settled;
  j["steady_state_p50_px"] = NumberOrNull(c.steady_p50_px);
  j["max_tilt_deg"] = NumberOrNull(c.max_tilt_deg);
  j["solve_p99_us"] = NumberOrNull(c.solve_p99_us);
  return j;
}

json SuiteJson(const server::Suite& suite, const std::filesystem::path& path,
               const std::vector<server::ControllerChoice>& controllers, const std::vector<SuiteJob>& jobs,
               const SuiteCommandOptions& options) {
  json list = json::array();
  auto add = [&](std::size_t ci, const json& type, const json& params, const std::string& label) {
    json scenarios = json::array();
    for (const SuiteJob& job : jobs)
      if (job.controller == ci) scenarios.push_back(CellJson(job));
    if (!scenarios.empty() || ci != kNoController)
      list.push_back({{"controller", label}, {"type", type}, {"params", params}, {"scenarios", scenarios}});
  };
  for (std::size_t ci = 0; ci < controllers.size(); ++ci) {
    const auto& c = controllers[ci];
    add(ci, c.type, c.params.empty() ? json(nullptr) : json(c.params), c.label);
  }
  add(kNoController, nullptr, nullptr, kKinematicController);
  return {{"suite", suite.name},
          {"file", path.string()},
          {"server", options.server.empty() ? json(nullptr) : json(options.server)},
          {"controllers", list}};
}

}  // namespace

SuiteCell CellFromRun(const server::RunMetrics& metrics) {
  SuiteCell c;
  c.count = static_cast<int>(metrics.vehicles.size());
  std::vector<double> settle, steady;
  for (const server::VehicleMetrics& v : metrics.vehicles) {
    if (v.status == "converged") ++c.successes;
    for (const server::SegmentMetrics& s : v.segments) {
      if (s.settle_time_s && std::isfinite(*s.settle_time_s)) {
        settle.push_back(*s.settle_time_s);
      } else {
        ++c.never_settled;
      }
      if (std::isfinite(s.steady_state_px)) steady.push_back(s.steady_state_px);
    }
    if (std::isfinite(v.max_tilt_deg) && !(v.max_tilt_deg <= c.max_tilt_deg)) c.max_tilt_deg = v.max_tilt_deg;
    if (v.solver.count > 0 && std::isfinite(v.solver.solve_us.p99) && !(v.solver.solve_us.p99 <= c.solve_p99_us))
      c.solve_p99_us = v.solver.solve_us.p99;
  }
  c.settle_count = static_cast<int>(settle.size());
  c.settle_p50_s = server::Percentile(settle, 50.0);
  c.steady_p50_px = server::Percentile(steady, 50.0);
  return c;
}

SuiteCell CellFromMonteCarloJson(const json& summary) {
  SuiteCell c;
  c.montecarlo = true;
  const json variants = summary.value("per_variant", json::array());
  if (!variants.is_array() || variants.empty()) return c;
  const json& v = variants[0];
  c.count = JsonInt(v, "trials");
  c.successes = JsonInt(v, "successes");
  const json ci = v.value("success_ci95", json::array());
  if (ci.is_array() && ci.size() == 2) {
    c.ci_low = ci[0].is_number() ? ci[0].get<double>() : SuiteCell::kNaN;
    c.ci_high = ci[1].is_number() ? ci[1].get<double>() : SuiteCell::kNaN;
  }
  auto p50 = [&v](const char* key) {
    const auto it = v.find(key);
    return it != v.end() && it->is_object() ? JsonNumber(*it, "p50") : SuiteCell::kNaN;
  };
  c.settle_p50_s = p50("settle_time_s");
  if (const auto it = v.find("settle_time_s"); it != v.end() && it->is_object()) {
    c.settle_count = JsonInt(*it, "count");
    c.never_settled = JsonInt(*it, "non_finite");
  }
  c.steady_p50_px = p50("steady_state_px");
  c.max_tilt_deg = p50("max_tilt_deg");
  c.solve_p99_us = p50("solve_p99_us");
  return c;
}

SuiteCellText FormatCell(const SuiteCell& c) {
  SuiteCellText t;
  t.success = std::to_string(c.successes) + "/" + std::to_string(c.count);
  if (c.montecarlo) t.success += " [" + Fixed(c.ci_low, 3) + ", " + Fixed(c.ci_high, 3) + "]";
  t.settle = Fixed(c.settle_p50_s, 2);
  t.steady = std::isfinite(c.steady_p50_px) ? server::CompactNumber(c.steady_p50_px) : "-";
  t.tilt = Fixed(c.max_tilt_deg, 1);
  t.solve = Fixed(c.solve_p99_us, 0);
  return t;
}

int SuiteCommand(const SuiteCommandOptions& options) {
  if (const Status loaded = LoadPlugins(options.plugins); !loaded) {
    std::fprintf(stderr, "error: %s\n", loaded.error().message.c_str());
    return 2;
  }
  const std::filesystem::path path = options.suite.empty() ? std::filesystem::path(kDefaultSuite) : options.suite;
  if (options.suite.empty() && !std::filesystem::exists(path)) {
    std::fprintf(stderr, "error: no SUITE.yaml given and no %s here (run from the repository root, or name a suite "
                         "file)\n", kDefaultSuite);
    return 2;
  }
  const Result<server::Suite> suite = server::LoadSuiteFile(path);
  if (!suite) {
    std::fprintf(stderr, "error: %s\n", suite.error().message.c_str());
    return 2;
  }
  std::vector<server::ControllerChoice> controllers;
  if (options.controllers.empty()) {
    controllers = suite->controllers;
  } else {
    for (const std::string& text : options.controllers) {
      Result<server::ControllerChoice> choice = server::ParseControllerChoice(text);
      if (!choice) {
        std::fprintf(stderr, "error: --controller %s\n", choice.error().message.c_str());
        return 2;
      }
      for (const auto& c : controllers) {
        if (c.label == choice->label) {
          std::fprintf(stderr, "error: --controller '%s' given twice\n", c.label.c_str());
          return 2;
        }
      }
      controllers.push_back(std::move(choice).value());
    }
  }
  if (!options.server.empty()) {
    if (const Result<ServerAddress> address = ParseServerAddress(options.server); !address) {
      std::fprintf(stderr, "error: %s\n", address.error().message.c_str());
      return 2;
    }
  }

  Prepared prepared = Prepare(*suite, path, controllers, options);
  if (!prepared.errors.empty()) {
    for (const std::string& e : prepared.errors) std::fprintf(stderr, "error: %s\n", e.c_str());
    return 2;
  }
  std::vector<SuiteJob>& jobs = prepared.jobs;
  const bool remote = !options.server.empty();
  const int rc = remote ? RunAllRemote(jobs, options) : RunAllInProcess(jobs, options);
  if (rc == 3) return rc;

  std::string header = "servobench suite " + suite->name + " (" + path.string() + "): " +
                       std::to_string(controllers.size()) + " controller(s) x " +
                       std::to_string(suite->scenarios.size()) + " scenario(s), " +
                       (remote ? "on " + options.server : std::string("in-process"));
  std::printf("%s", FormatTable(header, jobs, remote).c_str());
  std::fflush(stdout);
  int out_rc = rc;
  if (!options.json.empty() && !WriteJsonFile(options.json, SuiteJson(*suite, path, controllers, jobs, options)))
    out_rc = std::max(out_rc, 1);
  return out_rc;
}

}  // namespace servobench::client
