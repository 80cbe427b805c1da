// The dashboard's HTML pages, rendered on the server: every string that
// comes from a scenario or a client goes through HtmlEscape. The script
// (assets.cc) adds the live updates, the plots and the forms.
#include <cmath>
#include <cstdio>
#include <ctime>

#include "dashboard.h"
#include "svg.h"

namespace servobench::server::http {
namespace {

using json = nlohmann::json;

std::string Num(const json& v) {
  if (v.is_number_integer()) return std::to_string(v.get<long long>());
  if (!v.is_number()) return v.is_null() ? "–" : HtmlEscape(v.is_string() ? v.get<std::string>() : v.dump());
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v.get<double>());
  return buf;
}

std::string Time(std::int64_t unix_ms) {
  if (unix_ms <= 0) return "–";
  const std::time_t t = static_cast<std::time_t>(unix_ms / 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S", &tm);
  return buf;
}

std::string StateCell(const json& summary) {
  const std::string state = summary.value("state", "");
  return "<td class=\"state " + StatusClass(state) + "\" data-field=\"state\">" + HtmlEscape(state) + "</td>";
}

std::string ProgressCell(const json& summary) {
  std::string cell = "<td data-field=\"progress\">";
  if (summary.contains("progress")) {
    const json& p = summary["progress"];
    const long long done = p.value("done", 0LL), total = std::max(1LL, p.value("total", 1LL));
    cell += "<progress max=\"" + std::to_string(total) + "\" value=\"" + std::to_string(done) + "\"></progress> " +
            std::to_string(100 * done / total) + "%";
  }
  return cell + "</td>";
}

std::string JobLink(const std::string& id) {
  return "<a href=\"/jobs/" + HtmlEscape(UrlEncode(id)) + "\">" + HtmlEscape(id) + "</a>";
}

std::string MetricsTable(const json& vehicle) {
  std::string s =
      "<table class=\"metrics\"><thead><tr><th>segment</th><th>status</th><th>settle time (s)</th><th>steady-state "
      "(px)</th><th>RMS error (px)</th><th>overshoot (m)</th><th>max tilt (°)</th><th>min altitude (m)</th><th>max "
      "speed (m/s)</th><th>violations</th></tr></thead><tbody>";
  for (const json& seg : vehicle.value("segments", json::array())) {
    const std::string status = seg.value("status", "");
    s += "<tr><td>" + HtmlEscape(seg.value("name", "")) + "</td><td class=\"state " + StatusClass(status) +
         "\" title=\"" + HtmlEscape(seg.value("reason", "")) + "\">" + HtmlEscape(status) + "</td>";
    for (const char* k : {"settle_time_s", "steady_state_px", "feature_rms_px", "overshoot_m", "max_tilt_deg",
                          "min_altitude_m", "max_speed_mps", "constraint_violations"}) {
      s += "<td class=\"num\">" + Num(seg.value(k, json())) + "</td>";
    }
    s += "</tr>";
  }
  return s + "</tbody></table>";
}

std::string RunBody(const std::string& id, const json& metrics) {
  std::string s;
  for (const json& v : metrics.value("vehicles", json::array())) {
    const std::string name = v.value("name", "");
    s += "<section class=\"vehicle\"><h2>Vehicle " + HtmlEscape(name) + " <small>" +
         HtmlEscape(v.value("controller", "")) + " · " + HtmlEscape(v.value("kind", "")) + " · status <span class=\"" +
         StatusClass(v.value("status", "")) + "\">" + HtmlEscape(v.value("status", "")) + "</span></small></h2>";
    if (!v.value("reason", "").empty()) s += "<p class=\"reason\">" + HtmlEscape(v.value("reason", "")) + "</p>";
    s += MetricsTable(v);
    if (v.contains("solver") && v["solver"].is_object()) {
      const json& sv = v["solver"];
      s += "<p class=\"solver\">MPC: " + Num(sv.value("count", json())) + " solves, " +
           Num(sv.value("infeasible", json())) + " infeasible, " + Num(sv.value("fallbacks", json())) +
           " fallbacks; solve time p50 " + Num(sv.value("solve_us", json::object()).value("p50", json())) +
           " µs, p99 " + Num(sv.value("solve_us", json::object()).value("p99", json())) + " µs</p>";
    }
    const std::string src = "/jobs/" + UrlEncode(id) + "/plots?vehicle=" + UrlEncode(name);
    s += "<div class=\"plots\" data-src=\"" + HtmlEscape(src) + "\">Plots: replaying the run… (<a href=\"" +
         HtmlEscape(src) + "\">open</a>)</div>";
    s += "<p class=\"downloads\">Time series: <a href=\"/api/jobs/" + HtmlEscape(UrlEncode(id)) +
         "/timeseries.csv?vehicle=" + HtmlEscape(UrlEncode(name)) + "\">CSV</a> · <a href=\"/api/jobs/" +
         HtmlEscape(UrlEncode(id)) + "/timeseries?vehicle=" + HtmlEscape(UrlEncode(name)) +
         "\">JSON</a> · <a href=\"/api/jobs/" + HtmlEscape(UrlEncode(id)) + "/flightlog.csv?vehicle=" +
         HtmlEscape(UrlEncode(name)) + "\">flight log</a> (CSV, every tick, as <code>servobench run --log</code>)</p></section>";
  }
  return s;
}

Box QuantileBox(const std::string& label, const json& q) {
  const auto get = [&](const char* k) {
    return q.is_object() && q.contains(k) && q[k].is_number() ? q[k].get<double>() : std::nan("");
  };
  return Box{label, get("p5"), get("p50"), get("p95")};
}

std::string MonteCarloBody(const std::string& id, const json& mc) {
  const json variant_names = mc.value("variants", json());
  std::string s = "<p>" + Num(mc.value("trials", json())) + " trials × " +
                  (variant_names.is_array() ? std::to_string(std::max<std::size_t>(1, variant_names.size()))
                                            : Num(variant_names)) +
                  " variant(s), design " + HtmlEscape(mc.value("design", "")) + ", success: steady-state < " +
                  Num(mc.value("success_px", json())) + " px.</p>";
  s += "<table class=\"metrics\"><thead><tr><th>variant</th><th>trials</th><th>successes</th><th>success rate</th>"
       "<th>95% interval</th><th>never settled</th><th>failures</th></tr></thead><tbody>";
  std::vector<Box> settle, steady, tilt, solve;
  const json variants = mc.value("per_variant", json::array());
  for (const json& v : variants) {
    const std::string name = v.value("name", "");
    const double rate = v.value("success_rate", 0.0);
    const json ci = v.value("success_ci95", json::array());
    std::string failures;
    const json by_status = v.value("failures_by_status", json::object());
    for (const auto& [status, n] : by_status.items()) {
      failures += HtmlEscape(status) + " " + Num(n) + " ";
    }
    s += "<tr><td>" + HtmlEscape(name) + "</td><td class=\"num\">" + Num(v.value("trials", json())) +
         "</td><td class=\"num\">" + Num(v.value("successes", json())) + "</td><td class=\"num " +
         (rate >= 0.95 ? "good" : rate >= 0.5 ? "warn" : "bad") + "\">" + Num(100.0 * rate) + "%</td><td class=\"num\">" +
         (ci.size() == 2 ? Num(100.0 * ci[0].get<double>()) + "–" + Num(100.0 * ci[1].get<double>()) + "%" : "–") +
         "</td><td class=\"num\">" + Num(v.value("never_settled", json())) + "</td><td>" + failures + "</td></tr>";
    settle.push_back(QuantileBox(name, v.value("settle_time_s", json())));
    steady.push_back(QuantileBox(name, v.value("steady_state_px", json())));
    tilt.push_back(QuantileBox(name, v.value("max_tilt_deg", json())));
    solve.push_back(QuantileBox(name, v.value("solve_p99_us", json())));
  }
  s += "</tbody></table><p class=\"note\">Boxes span the 5th to 95th percentile of the trials, the line is the "
       "median.</p><div class=\"grid\">";
  s += BoxPlot("Settle time", "s", settle) + BoxPlot("Steady-state error", "px", steady) +
       BoxPlot("Max tilt", "deg", tilt) + BoxPlot("MPC solve time p99", "µs", solve) + "</div>";
  for (const json& v : variants) {
    const json worst = v.value("worst", json::array());
    if (worst.empty()) continue;
    s += "<h3>Worst trials of " + HtmlEscape(v.value("name", "")) + "</h3><table class=\"metrics\"><thead><tr><th>trial"
         "</th><th>status</th><th>steady-state (px)</th><th>settle (s)</th><th>replay</th></tr></thead><tbody>";
    for (const json& t : worst) {
      const std::string cmd = "curl -s http://HOST/api/jobs/" + UrlEncode(id) + "/scenario.yaml -o " + id +
                              ".yaml && servobench run " + id + ".yaml --trial " + Num(t.value("trial", json())) +
                              " --variant '" + v.value("name", "") + "' --plots trial" + Num(t.value("trial", json()));
      s += "<tr><td class=\"num\">" + Num(t.value("trial", json())) + "</td><td class=\"state " +
           StatusClass(t.value("status", "")) + "\">" + HtmlEscape(t.value("status", "")) + "</td><td class=\"num\">" +
           Num(t.value("steady_state_px", json())) + "</td><td class=\"num\">" + Num(t.value("settle_time_s", json())) +
           "</td><td><code class=\"copy\">" + HtmlEscape(cmd) + "</code></td></tr>";
    }
    s += "</tbody></table>";
  }
  return s;
}

PlotSpec Plot(std::string title, std::string x_label, std::string y_label) {
  PlotSpec p;
  p.title = std::move(title);
  p.x_label = std::move(x_label);
  p.y_label = std::move(y_label);
  return p;
}

Series Line(std::string label, std::string color, std::vector<double> x, std::vector<double> y, bool dashed = false) {
  Series s;
  s.label = std::move(label);
  s.color = std::move(color);
  s.x = std::move(x);
  s.y = std::move(y);
  s.dashed = dashed;
  return s;
}

}  // namespace

std::string Dashboard::Page(const std::string& title, const std::string& body) const {
  return "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + HtmlEscape(title) +
         " · servobench</title><meta name=\"viewport\" content=\"width=device-width\"><link rel=\"stylesheet\" "
         "href=\"/static/style.css\"><script src=\"/static/app.js\" defer></script></head><body><nav><b>servobench"
         "</b><a href=\"/jobs\">Jobs</a><a href=\"/submit\">Submit</a><a href=\"/compare\">Compare</a><span>" +
         HtmlEscape(std::string(kSoftwareVersion)) + "</span></nav><main><h1>" + HtmlEscape(title) + "</h1>" + body +
         "</main></body></html>";
}

Response Dashboard::JobsPage(const Target& target) {
  const Response list = ListJobs(target);
  if (list.status != 200) return HtmlResponse(400, Page("Jobs", "<p class=\"bad\">" + HtmlEscape(list.body) + "</p>"));
  const json j = json::parse(list.body);
  const auto q = [&](const char* k) {
    const auto it = target.query.find(k);
    return it == target.query.end() ? std::string() : it->second;
  };
  std::string s = "<form class=\"filters\" method=\"get\" action=\"/jobs\"><select name=\"state\"><option value=\"\">any "
                  "state</option>";
  for (const char* st : {"queued", "running", "finished", "failed", "cancelled", "interrupted"}) {
    s += std::string("<option") + (q("state") == st ? " selected" : "") + ">" + st + "</option>";
  }
  s += "</select><input name=\"scenario\" placeholder=\"scenario\" value=\"" + HtmlEscape(q("scenario")) +
       "\"><input name=\"controller\" placeholder=\"controller\" value=\"" + HtmlEscape(q("controller")) +
       "\"><button>Filter</button></form>";
  s += "<form method=\"get\" action=\"/compare\"><table id=\"jobs\"><thead><tr><th></th><th>job</th><th>kind</th><th>"
       "scenario</th><th>state</th><th>progress</th><th>submitted (UTC)</th><th>finished (UTC)</th></tr></thead><tbody>";
  for (const json& job : j["jobs"]) {
    const std::string id = job["job_id"];
    s += "<tr data-job=\"" + HtmlEscape(id) + "\"><td><input type=\"checkbox\" name=\"id\" value=\"" + HtmlEscape(id) +
         "\"></td><td>" + JobLink(id) + "</td><td>" + HtmlEscape(job.value("kind", "")) + "</td><td>" +
         HtmlEscape(job.value("scenario", "")) + "</td>" + StateCell(job) + ProgressCell(job) + "<td>" +
         Time(job.value("submitted_unix_ms", 0LL)) + "</td><td>" + Time(job.value("finished_unix_ms", 0LL)) + "</td></tr>";
  }
  s += "</tbody></table><button>Compare selected</button></form>";
  const long long offset = j["offset"], limit = j["limit"], total = j["total"];
  std::string base = "/jobs?state=" + UrlEncode(q("state")) + "&scenario=" + UrlEncode(q("scenario")) +
                     "&controller=" + UrlEncode(q("controller")) + "&limit=" + std::to_string(limit) + "&offset=";
  s += "<p class=\"pages\">" + std::to_string(total) + " job(s). ";
  if (offset > 0) s += "<a href=\"" + HtmlEscape(base + std::to_string(std::max(0LL, offset - limit))) + "\">newer</a> ";
  if (offset + limit < total) s += "<a href=\"" + HtmlEscape(base + std::to_string(offset + limit)) + "\">older</a>";
  s += "</p><p class=\"live\" id=\"live\">live updates: connecting…</p>";
  return HtmlResponse(200, Page("Jobs", s));
}

Response Dashboard::JobPage(const std::string& job_id) {
  const auto record = store_.Get(job_id);
  if (!record) return HtmlResponse(404, Page("Not found", "<p>No job " + HtmlEscape(job_id) + ".</p>"));
  const json summary = Summary(*record, ActiveById());
  const std::string id_url = "/api/jobs/" + HtmlEscape(UrlEncode(job_id));
  std::string s = "<table class=\"info\" data-job=\"" + HtmlEscape(job_id) + "\" data-reload=\"1\"><tr><th>state</th>" +
                  StateCell(summary) + "</tr><tr><th>progress</th>" + ProgressCell(summary) +
                  "</tr><tr><th>kind</th><td>" + HtmlEscape(record->kind) + "</td></tr><tr><th>scenario</th><td>" +
                  HtmlEscape(record->scenario_name) + "</td></tr><tr><th>SHA-256</th><td><code>" +
                  HtmlEscape(record->scenario_hash) + "</code></td></tr><tr><th>software</th><td>" +
                  HtmlEscape(record->software_version) + "</td></tr><tr><th>options</th><td><code>" +
                  HtmlEscape(record->options_json) + "</code></td></tr><tr><th>submitted / started / finished (UTC)</th><td>" +
                  Time(record->submitted_unix_ms) + " / " + Time(record->started_unix_ms) + " / " +
                  Time(record->finished_unix_ms) + "</td></tr>";
  if (!record->error.empty()) s += "<tr><th>error</th><td class=\"bad\">" + HtmlEscape(record->error) + "</td></tr>";
  s += "</table><p class=\"actions\">";
  if (!IsTerminal(record->state)) s += "<button data-post=\"" + id_url + "/cancel\">Cancel</button> ";
  s += "<button data-post=\"" + id_url + "/resubmit\" data-follow=\"1\">Resubmit</button> <span id=\"action-result\">"
       "</span></p><p class=\"downloads\">Downloads: <a href=\"" + id_url + "/scenario.yaml\">scenario YAML</a>";
  if (!record->metrics_json.empty()) {
    s += " · <a href=\"" + id_url + "/metrics\">metrics JSON</a>";
    if (record->kind == "run") s += " · <a href=\"" + id_url + "/metrics.csv\">metrics CSV</a>";
  }
  s += "</p>";
  if (!record->metrics_json.empty()) {
    const json metrics = json::parse(record->metrics_json, nullptr, false);
    s += record->kind == "montecarlo" ? MonteCarloBody(job_id, metrics) : RunBody(job_id, metrics);
  }
  return HtmlResponse(200, Page((record->kind == "montecarlo" ? "Monte Carlo job " : "Job ") + job_id, s));
}

void Dashboard::PlotsFragment(const std::string& job_id, const Target& target, Respond respond) {
  const auto record = store_.Get(job_id);
  if (!record || record->kind != "run" || record->state != JobState::kFinished) {
    return respond(HtmlResponse(404, "<p>No finished run job " + HtmlEscape(job_id) + ".</p>"));
  }
  const auto v = target.query.find("vehicle");
  const std::string vehicle = v == target.query.end() ? std::string() : v->second;
  replayer_.Get(job_id, record->scenario_yaml, record->options_json,
                [respond, vehicle](std::shared_ptr<const Replay> replay, const std::string& error) {
                  if (!replay) return respond(HtmlResponse(409, "<p class=\"bad\">" + HtmlEscape(error) + "</p>"));
                  for (const VehicleSeries& s : replay->vehicles) {
                    if (!vehicle.empty() && s.name != vehicle) continue;
                    std::vector<double> marks;
                    for (const auto& seg : s.segments) marks.push_back(seg.start_s);
                    PlotSpec err = Plot("Feature error", "t (s)", "RMS error (px)");
                    err.series.push_back(Line("RMS", "#1f77b4", s.t_s, s.feature_rms_px));
                    err.x_marks = marks;
                    PlotSpec vel = Plot("Velocity and reference x*", "t (s)", "m/s");
                    vel.x_marks = marks;
                    static const char* kColors[] = {"#d62728", "#2ca02c", "#1f77b4"};
                    for (int a = 0; a < 3; ++a) {
                      Series meas = Line(std::string(1, "xyz"[a]), kColors[a], s.t_s, {});
                      Series ref = Line(std::string(1, "xyz"[a]) + "*", kColors[a], s.t_s, {}, true);
                      for (std::size_t i = 0; i < s.t_s.size(); ++i) {
                        meas.y.push_back(s.v_W_mps[i][a]);
                        ref.y.push_back(s.v_ref_W_mps[i][a]);
                      }
                      vel.series.push_back(std::move(meas));
                      vel.series.push_back(std::move(ref));
                    }
                    PlotSpec img = Plot("Image-plane tracks (× goal)", "u (px)", "v (px)");
                    img.x_min = 0;
                    img.x_max = s.image_width_px;
                    img.y_min = 0;
                    img.y_max = s.image_height_px;
                    img.y_down = true;
                    img.crosses = s.goal_px;
                    for (const auto& track : s.tracks_px) {
                      Series t = Line("", "#9467bd", {}, {});
                      for (const auto& p : track) {
                        t.x.push_back(p[0]);
                        t.y.push_back(p[1]);
                      }
                      img.series.push_back(std::move(t));
                    }
                    std::string html = "<div class=\"grid\">" + LinePlot(err) + LinePlot(vel) + LinePlot(img);
                    if (!s.solve_us.empty()) html += Histogram("MPC solve time (up to p99)", "µs", s.solve_us, 30);
                    return respond(HtmlResponse(200, html + "</div>"));
                  }
                  respond(HtmlResponse(404, "<p>No vehicle " + HtmlEscape(vehicle) + ".</p>"));
                });
}

Response Dashboard::ComparePage(const Target& target) {
  std::string s = "<form method=\"get\" action=\"/compare\"><input name=\"ids\" size=\"60\" placeholder=\"job ids, "
                  "comma-separated\"><button>Compare</button></form>";
  if (target.query.empty()) return HtmlResponse(200, Page("Compare", s));
  auto jobs = CompareJobs(target);
  if (auto* error = std::get_if<Response>(&jobs)) {
    const json e = json::parse(error->body, nullptr, false);
    return HtmlResponse(error->status, Page("Compare", s + "<p class=\"bad\">" + HtmlEscape(e.value("message", "")) + "</p>"));
  }
  const json c = CompareJson(std::get<std::vector<JobRecord>>(jobs));
  static const char* kCols[] = {"settle_time_s", "steady_state_px", "feature_rms_px", "overshoot_m", "max_tilt_deg"};
  if (c["same_scenario"]) {
    s += "<p>Same scenario: per segment, each job's value and its difference from the first job.</p><table "
         "class=\"metrics\"><thead><tr><th>vehicle/segment</th><th>metric</th>";
    for (const json& j : c["jobs"]) s += "<th>" + JobLink(j["job_id"]) + "</th>";
    s += "</tr></thead><tbody>";
    for (const json& d : c["differences"]) {
      for (const char* m : kCols) {
        const json& md = d["metrics"][m];
        s += "<tr><td>" + HtmlEscape(d.value("key", "")) + "</td><td>" + m + "</td>";
        for (std::size_t i = 0; i < md["values"].size(); ++i) {
          const json& delta = md["delta_vs_first"][i];
          const std::string cls = i == 0 || !delta.is_number() || delta.get<double>() == 0.0 ? ""
                                  : delta.get<double>() < 0                                   ? "good"
                                                                                              : "bad";
          s += "<td class=\"num " + cls + "\">" + Num(md["values"][i]) +
               (i > 0 && delta.is_number() ? " (" + std::string(delta.get<double>() >= 0 ? "+" : "") + Num(delta) + ")" : "") +
               "</td>";
        }
        s += "</tr>";
      }
    }
    s += "</tbody></table>";
  } else {
    s += "<p>Different scenarios: the suite table, one row per job, vehicle and segment.</p><table class=\"metrics\">"
         "<thead><tr><th>job</th><th>scenario</th><th>controller</th><th>vehicle</th><th>segment</th><th>status</th>";
    for (const char* m : kCols) s += std::string("<th>") + m + "</th>";
    s += "</tr></thead><tbody>";
    for (const json& r : c["rows"]) {
      s += "<tr><td>" + JobLink(r["job_id"]) + "</td><td>" + HtmlEscape(r.value("scenario", "")) + "</td><td>" +
           HtmlEscape(r.value("controller", "")) + "</td><td>" + HtmlEscape(r.value("vehicle", "")) + "</td><td>" +
           HtmlEscape(r.value("segment", "")) + "</td><td class=\"state " + StatusClass(r.value("status", "")) + "\">" +
           HtmlEscape(r.value("status", "")) + "</td>";
      for (const char* m : kCols) s += "<td class=\"num\">" + Num(r.value(m, json())) + "</td>";
      s += "</tr>";
    }
    s += "</tbody></table>";
  }
  return HtmlResponse(200, Page("Compare", s));
}

Response Dashboard::SubmitPage() {
  const std::string s =
      "<form id=\"submit-form\"><label>Scenario YAML<br><textarea name=\"scenario\" rows=\"20\" cols=\"90\" "
      "spellcheck=\"false\"></textarea></label><div class=\"field-error\" id=\"err-scenario\"></div>"
      "<label>or upload <input type=\"file\" id=\"scenario-file\" accept=\".yaml,.yml\"></label>"
      "<p><label>kind <select name=\"kind\"><option>run</option><option>montecarlo</option></select></label> "
      "<label>seed <input name=\"seed\" size=\"12\"></label><span class=\"field-error\" id=\"err-seed\"></span> "
      "<label>trials <input name=\"trials\" size=\"8\"></label><span class=\"field-error\" id=\"err-trials\"></span></p>"
      "<div class=\"field-error\" id=\"err-other\"></div><button>Submit</button></form>"
      "<p class=\"note\">Jobs submitted here are detached: they run to the end whether or not this page stays open.</p>";
  return HtmlResponse(200, Page("Submit a scenario", s));
}

Response Dashboard::LoginPage() {
  return HtmlResponse(200, Page("Log in", "<form id=\"login-form\"><label>Server token <input type=\"password\" "
                                          "name=\"token\" autocomplete=\"current-password\"></label> <button>Log in"
                                          "</button></form><div class=\"field-error\" id=\"err-token\"></div>"));
}

}  // namespace servobench::server::http
