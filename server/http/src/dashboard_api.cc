// The dashboard's JSON API (docs/service.md, "Web dashboard") and the
// dispatch of every route.
#include <algorithm>
#include <random>

#include "dashboard.h"
#include "protocol_call.h"
#include "servobench/server/protocol/protocol.h"
#include "servobench/server/scenario/montecarlo.h"
#include "servobench/server/scenario/scenario.h"

namespace servobench::server::http {
namespace {

using json = nlohmann::json;
namespace bhttp = boost::beast::http;
namespace proto = protocol;

constexpr double kWriteTimeoutS = 120.0;  // a submit's scenario check may take seconds
// GET /api/jobs filters and pages the newest this many stored jobs (summaries, in memory).
constexpr int kMaxListedJobs = 100000;

Response NotFound(const std::string& what) { return ApiError(404, "not_found", what); }

// A protocol reply to an HTTP response: errors keep their code and message.
Response FromProtocol(const json& reply, unsigned ok_status, json ok_body) {
  if (reply.value("type", "") == "error") {
    const std::string code = reply.value("code", "internal");
    return ApiError(HttpStatusOf(code), code, reply.value("message", ""));
  }
  return JsonResponse(ok_status, ok_body);
}

std::string RandomHex(int bytes) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::random_device rd;
  std::string out;
  for (int i = 0; i < bytes; ++i) {
    const unsigned v = rd() & 0xffu;
    out += kHex[v >> 4];
    out += kHex[v & 15];
  }
  return out;
}

}  // namespace

Dashboard::Dashboard(Service& service, const HttpOptions& options, boost::asio::ip::tcp::endpoint protocol_endpoint,
                     bool login_required)
    : service_(service),
      store_(service.store()),
      options_(options),
      protocol_endpoint_(protocol_endpoint),
      login_required_(login_required),
      replayer_(service.io_context(), service.options().limits, options.replay_cache_jobs) {}

void Dashboard::Stop() { replayer_.Stop(); }

bool Dashboard::Authorized(const Request& request) const {
  if (!login_required_) return true;
  const auto auth = request.find(bhttp::field::authorization);
  if (auth != request.end()) {
    const std::string_view value(auth->value().data(), auth->value().size());
    constexpr std::string_view kBearer = "Bearer ";
    return value.substr(0, kBearer.size()) == kBearer &&
           SecureEquals(value.substr(kBearer.size()), service_.options().token);
  }
  const auto cookie = request.find(bhttp::field::cookie);
  if (cookie == request.end()) return false;
  const std::string session = CookieValue(std::string_view(cookie->value().data(), cookie->value().size()), "sb_session");
  return !session.empty() && sessions_.count(session) > 0;
}

void Dashboard::Handle(const Request& request, Respond respond) {
  const auto target = ParseTarget(std::string_view(request.target().data(), request.target().size()));
  if (!target) return respond(ApiError(400, "bad_request", "request target: malformed path or query"));
  const std::vector<std::string> parts = SplitPath(target->path);
  const bool get = request.method() == bhttp::verb::get || request.method() == bhttp::verb::head;
  const bool post = request.method() == bhttp::verb::post;
  if (!get && !post) return respond(ApiError(405, "method_not_allowed", "only GET, HEAD and POST"));
  if (post) {
    // CSRF: only JSON bodies (a cross-site form cannot send them without a
    // preflight this server never grants) and only from this origin.
    const auto type = request.find(bhttp::field::content_type);
    if (type == request.end() || type->value().substr(0, 16) != "application/json") {
      return respond(ApiError(415, "unsupported_media_type", "POST bodies must be Content-Type: application/json"));
    }
    const auto origin = request.find(bhttp::field::origin);
    const auto host = request.find(bhttp::field::host);
    if (origin != request.end() &&
        (host == request.end() || origin->value() != "http://" + std::string(host->value()))) {
      return respond(ApiError(403, "forbidden", "cross-origin POST refused (Origin does not match Host)"));
    }
  }
  if (post && target->path == "/login") return respond(Login(request.body()));
  if (get && target->path == "/login") return respond(LoginPage());
  if (get && parts.size() == 2 && parts[0] == "static") {
    Response r = StaticAsset(parts[1]);
    return respond(std::move(r));
  }
  if (!Authorized(request)) {
    if (!parts.empty() && parts[0] == "api") return respond(ApiError(401, "unauthorized", "log in or send Authorization: Bearer <token>"));
    Response r = HtmlResponse(303, "");
    r.headers.emplace_back("Location", "/login");
    return respond(std::move(r));
  }
  if (!parts.empty() && parts[0] == "api") return Api(request, *target, parts, std::move(respond));
  if (!get) return respond(ApiError(405, "method_not_allowed", "POST goes to /api/..."));
  if (parts.empty()) {
    Response r = HtmlResponse(303, "");
    r.headers.emplace_back("Location", "/jobs");
    return respond(std::move(r));
  }
  if (parts.size() == 1 && parts[0] == "jobs") return respond(JobsPage(*target));
  if (parts.size() == 2 && parts[0] == "jobs") return respond(JobPage(parts[1]));
  if (parts.size() == 3 && parts[0] == "jobs" && parts[2] == "plots") {
    return PlotsFragment(parts[1], *target, std::move(respond));
  }
  if (parts.size() == 1 && parts[0] == "compare") return respond(ComparePage(*target));
  if (parts.size() == 1 && parts[0] == "submit") return respond(SubmitPage());
  respond(HtmlResponse(404, Page("Not found", "<p>No page " + HtmlEscape(target->path) + ".</p>")));
}

void Dashboard::Api(const Request& request, const Target& target, const std::vector<std::string>& parts,
                    Respond respond) {
  const bool post = request.method() == bhttp::verb::post;
  if (parts.size() == 2 && parts[1] == "jobs") {
    if (post) return Submit(request.body(), std::move(respond));
    return respond(ListJobs(target));
  }
  if (parts.size() == 2 && parts[1] == "compare" && !post) return respond(Compare(target));
  if (parts.size() < 3 || parts[1] != "jobs") return respond(NotFound("no API route " + target.path));
  const std::string& id = parts[2];
  if (parts.size() == 3 && !post) return respond(GetJob(id));
  if (parts.size() == 4 && post && parts[3] == "cancel") return Cancel(id, std::move(respond));
  if (parts.size() == 4 && post && parts[3] == "resubmit") return Resubmit(id, std::move(respond));
  if (parts.size() == 4 && !post) {
    if (parts[3] == "metrics") return respond(GetMetrics(id, false));
    if (parts[3] == "metrics.csv") return respond(GetMetrics(id, true));
    if (parts[3] == "timeseries") return GetTimeSeries(id, target, SeriesFormat::kJson, std::move(respond));
    if (parts[3] == "timeseries.csv") return GetTimeSeries(id, target, SeriesFormat::kCsv, std::move(respond));
    if (parts[3] == "flightlog.csv") return GetTimeSeries(id, target, SeriesFormat::kFlightLog, std::move(respond));
    if (parts[3] == "scenario.yaml") {
      const auto record = store_.Get(id);
      if (!record) return respond(ApiError(404, "unknown_job", "no job '" + id + "'"));
      Response r;
      r.content_type = "application/yaml; charset=utf-8";
      r.body = record->scenario_yaml;
      r.headers.emplace_back("Content-Disposition", "attachment; filename=\"" + id + ".yaml\"");
      return respond(std::move(r));
    }
  }
  respond(post ? ApiError(405, "method_not_allowed", "no POST route " + target.path) : NotFound("no API route " + target.path));
}

json Dashboard::ActiveById() const {
  json by_id = json::object();
  for (const json& j : service_.ActiveJobs()) by_id[j["job_id"].get<std::string>()] = j;
  return by_id;
}

std::string Dashboard::ActiveJobsJson() const { return service_.ActiveJobs().dump(); }

json Dashboard::Summary(const JobRecord& r, const json& active) const {
  json j = {{"job_id", r.job_id},
            {"kind", r.kind},
            {"state", ToString(r.state)},
            {"scenario", r.scenario_name},
            {"scenario_hash", r.scenario_hash},
            {"submitted_unix_ms", r.submitted_unix_ms},
            {"started_unix_ms", r.started_unix_ms},
            {"finished_unix_ms", r.finished_unix_ms},
            {"error", r.error}};
  if (const auto a = active.find(r.job_id); a != active.end()) {
    j["state"] = (*a)["state"];  // the service's view is newer than the row
    j["progress"] = {{"done", (*a)["done"]}, {"total", (*a)["total"]}, {"unit", (*a)["unit"]}};
  }
  return j;
}

const std::set<std::string>& Dashboard::ControllersOf(const std::string& job_id) {
  if (auto it = controllers_.find(job_id); it != controllers_.end()) return it->second;
  std::set<std::string> types;
  if (const auto record = store_.Get(job_id)) {
    std::string yaml = record->scenario_yaml;
    if (record->kind == "montecarlo") {
      const MonteCarloLoad mc = ParseMonteCarlo(yaml);
      yaml = mc.spec ? mc.base_yaml : std::string();
    }
    const ScenarioLoad load = ParseScenario(yaml);
    if (load.scenario) {
      for (const VehicleSpec& v : load.scenario->vehicles) types.insert(v.controller.type);
    }
  }
  return controllers_[job_id] = std::move(types);
}

Response Dashboard::ListJobs(const Target& target) {
  const IntParam limit = QueryInt(target.query, "limit", 50, 1, 1000);
  const IntParam offset = QueryInt(target.query, "offset", 0, 0, 1LL << 40);
  if (!limit.error.empty() || !offset.error.empty()) {
    return ApiError(400, "bad_field", limit.error.empty() ? offset.error : limit.error);
  }
  const auto get = [&](const char* key) {
    const auto it = target.query.find(key);
    return it == target.query.end() ? std::string() : it->second;
  };
  const std::string state = get("state"), scenario = get("scenario"), controller = get("controller"), kind = get("kind");
  if (!state.empty() && !ParseJobState(state)) {
    return ApiError(400, "bad_field",
                    "state: must be one of queued, running, finished, failed, cancelled, interrupted, got '" + state + "'");
  }
  const json active = ActiveById();
  json jobs = json::array();
  long long matched = 0;
  for (const JobRecord& r : store_.List(kMaxListedJobs)) {
    json s = Summary(r, active);
    if (!state.empty() && s["state"] != state) continue;
    if (!kind.empty() && r.kind != kind) continue;
    if (!scenario.empty() && r.scenario_name != scenario) continue;
    if (!controller.empty() && ControllersOf(r.job_id).count(controller) == 0) continue;
    if (matched >= offset.value && matched < offset.value + limit.value) jobs.push_back(std::move(s));
    ++matched;
  }
  return JsonResponse(200, {{"jobs", jobs}, {"total", matched}, {"offset", offset.value}, {"limit", limit.value}});
}

Response Dashboard::GetJob(const std::string& job_id) {
  const auto record = store_.Get(job_id);
  if (!record) return ApiError(404, "unknown_job", "no job '" + job_id + "'");
  json j = Summary(*record, ActiveById());
  j["scenario_yaml"] = record->scenario_yaml;
  j["scenario_sha256"] = record->scenario_hash;
  j["software_version"] = record->software_version;
  j["options"] = json::parse(record->options_json.empty() ? "{}" : record->options_json, nullptr, false);
  j["client"] = record->client;
  j["detached"] = record->detached;
  j["controllers"] = ControllersOf(job_id);
  return JsonResponse(200, j);
}

Response Dashboard::GetMetrics(const std::string& job_id, bool csv) {
  const auto record = store_.Get(job_id);
  if (!record) return ApiError(404, "unknown_job", "no job '" + job_id + "'");
  if (record->metrics_json.empty()) {
    return ApiError(409, "no_metrics", "job '" + job_id + "' is " + std::string(ToString(record->state)) + ": no metrics");
  }
  const json metrics = json::parse(record->metrics_json, nullptr, false);
  if (!csv) {
    Response r = JsonResponse(200, metrics);
    r.headers.emplace_back("Content-Disposition", "inline; filename=\"" + job_id + ".json\"");
    return r;
  }
  if (record->kind != "run") return ApiError(409, "no_metrics", "metrics.csv: only run jobs (this is " + record->kind + ")");
  Response r;
  r.content_type = "text/csv; charset=utf-8";
  r.headers.emplace_back("Content-Disposition", "attachment; filename=\"" + job_id + ".csv\"");
  r.body = "vehicle,controller,segment,status,reason,settle_time_s,steady_state_px,feature_rms_px,overshoot_m,"
           "max_tilt_deg,min_altitude_m,max_speed_mps,constraint_violations\n";
  const auto cell = [](const json& v) {
    if (v.is_string()) {
      std::string s = v.get<std::string>();
      std::replace(s.begin(), s.end(), ',', ';');
      std::replace(s.begin(), s.end(), '\n', ' ');
      return s;
    }
    return v.is_null() ? std::string() : v.dump();
  };
  for (const json& v : metrics.value("vehicles", json::array())) {
    for (const json& s : v.value("segments", json::array())) {
      r.body += cell(v.value("name", json())) + "," + cell(v.value("controller", json())) + "," +
                cell(s.value("name", json()));
      for (const char* k : {"status", "reason", "settle_time_s", "steady_state_px", "feature_rms_px", "overshoot_m",
                            "max_tilt_deg", "min_altitude_m", "max_speed_mps", "constraint_violations"}) {
        r.body += ',';
        r.body += cell(s.value(k, json()));
      }
      r.body += "\n";
    }
  }
  return r;
}

namespace {

// The down-sampled series as CSV (GET .../timeseries.csv).
Response SeriesCsv(const VehicleSeries& series) {
  Response r;
  r.content_type = "text/csv; charset=utf-8";
  r.body = "t_s,feature_rms_px,vx,vy,vz,vx_ref,vy_ref,vz_ref\n";
  for (std::size_t i = 0; i < series.t_s.size(); ++i) {
    r.body += std::to_string(series.t_s[i]) + "," + std::to_string(series.feature_rms_px[i]);
    for (const auto* row : {&series.v_W_mps[i], &series.v_ref_W_mps[i]}) {
      for (double x : *row) {
        r.body += ',';
        r.body += std::to_string(x);
      }
    }
    r.body += "\n";
  }
  return r;
}

}  // namespace

void Dashboard::GetTimeSeries(const std::string& job_id, const Target& target, SeriesFormat format, Respond respond) {
  const auto record = store_.Get(job_id);
  if (!record) return respond(ApiError(404, "unknown_job", "no job '" + job_id + "'"));
  if (record->kind != "run") return respond(ApiError(409, "no_timeseries", "only run jobs have time series"));
  const auto v = target.query.find("vehicle");
  const std::string vehicle = v == target.query.end() ? std::string() : v->second;
  replayer_.Get(job_id, record->scenario_yaml, record->options_json,
                [respond, vehicle, format, job_id](std::shared_ptr<const Replay> replay, const std::string& error) {
                  if (!replay) return respond(ApiError(409, "no_timeseries", error));
                  const VehicleSeries* series = nullptr;
                  std::size_t index = 0;
                  for (; index < replay->vehicles.size(); ++index) {
                    if (vehicle.empty() || replay->vehicles[index].name == vehicle) {
                      series = &replay->vehicles[index];
                      break;
                    }
                  }
                  if (series == nullptr) return respond(ApiError(404, "not_found", "vehicle: no vehicle '" + vehicle + "'"));
                  if (format == SeriesFormat::kJson) return respond(JsonResponse(200, ToJson(*series)));
                  if (format == SeriesFormat::kCsv) return respond(SeriesCsv(*series));
                  if (!series->flight_log) {
                    return respond(ApiError(409, "no_flight_log",
                                            "vehicle: flight logs are kept for the first " +
                                                std::to_string(kMaxFlightLogVehicles) + " vehicles of a job"));
                  }
                  Response r;
                  r.content_type = "text/csv; charset=utf-8";
                  r.body = estimation::FormatFlightLogCsv(*series->flight_log);
                  r.headers.emplace_back("Content-Disposition",
                                         "attachment; filename=\"" + job_id + "-vehicle" + std::to_string(index) + ".csv\"");
                  respond(std::move(r));
                });
}

void Dashboard::Submit(const std::string& body, Respond respond) {
  // The body is the protocol's submit without type and id: the same parser
  // (bad_json, duplicate keys, depth) and then the same request checks.
  auto parsed = proto::ParseJsonLine(body);
  if (auto* error = std::get_if<proto::RequestError>(&parsed)) {
    return respond(ApiError(400, proto::ToString(error->code), error->message));
  }
  json request = std::get<json>(std::move(parsed));
  if (!request.is_object()) return respond(ApiError(400, "bad_json", "body: expected a JSON object"));
  for (const char* reserved : {"type", "id"}) {
    if (request.contains(reserved)) {
      return respond(ApiError(400, "unknown_field", std::string("submit: unknown field \"") + reserved + "\""));
    }
  }
  request["type"] = "submit";
  if (!request.contains("options") || request["options"].is_null()) request["options"] = json::object();
  if (request["options"].is_object()) request["options"]["detach"] = true;  // a web job outlives its request
  ProtocolCall(service_.io_context(), protocol_endpoint_, service_.options().token, request, kWriteTimeoutS,
               [respond](json reply) {
                 const std::string id = reply.value("job_id", "");
                 respond(FromProtocol(reply, 202, {{"job_id", id}, {"state", "queued"}, {"url", "/jobs/" + id}}));
               });
}

void Dashboard::Resubmit(const std::string& job_id, Respond respond) {
  // The protocol's resubmit: the stored scenario text, kind and options are
  // read and checked by the service, as for `servobench results resubmit`.
  ProtocolCall(service_.io_context(), protocol_endpoint_, service_.options().token,
               {{"type", "resubmit"}, {"job_id", job_id}, {"options", {{"detach", true}}}}, kWriteTimeoutS,
               [respond](json reply) {
                 const std::string id = reply.value("job_id", "");
                 respond(FromProtocol(reply, 202, {{"job_id", id}, {"state", "queued"}, {"url", "/jobs/" + id}}));
               });
}

void Dashboard::Cancel(const std::string& job_id, Respond respond) {
  ProtocolCall(service_.io_context(), protocol_endpoint_, service_.options().token,
               {{"type", "cancel"}, {"job_id", job_id}}, kWriteTimeoutS, [respond, job_id](json reply) {
                 respond(FromProtocol(reply, 200, {{"job_id", job_id}, {"cancelled", true}}));
               });
}

Response Dashboard::Login(const std::string& body) {
  const json j = json::parse(body, nullptr, false);
  if (!j.is_object() || !j.contains("token") || !j["token"].is_string()) {
    return ApiError(400, "bad_field", "token: expected a JSON object {\"token\": \"...\"}");
  }
  if (!login_required_) return JsonResponse(200, {{"ok", true}});
  if (!SecureEquals(j["token"].get<std::string>(), service_.options().token)) {
    return ApiError(401, "unauthorized", "token: wrong token");
  }
  std::string session = RandomHex(32);
  if (sessions_.size() > 10000) sessions_.erase(sessions_.begin());  // bounded
  sessions_.insert(session);
  Response r = JsonResponse(200, {{"ok", true}});
  r.headers.emplace_back("Set-Cookie", "sb_session=" + session + "; Path=/; HttpOnly; SameSite=Strict");
  return r;
}

Response Dashboard::Compare(const Target& target) {
  auto jobs = CompareJobs(target);
  if (auto* error = std::get_if<Response>(&jobs)) return *error;
  return JsonResponse(200, CompareJson(std::get<std::vector<JobRecord>>(jobs)));
}

std::variant<std::vector<JobRecord>, Response> Dashboard::CompareJobs(const Target& target) const {
  std::vector<std::string> ids;
  if (const auto it = target.query.find("ids"); it != target.query.end()) {
    std::string_view rest = it->second;
    while (!rest.empty()) {
      const auto comma = rest.find(',');
      if (comma != 0) ids.emplace_back(rest.substr(0, comma));
      rest = comma == std::string_view::npos ? std::string_view() : rest.substr(comma + 1);
    }
  }
  for (const auto& [key, value] : target.pairs) {
    if (key == "id" && !value.empty()) ids.push_back(value);
  }
  for (const char* key : {"a", "b"}) {
    if (const auto it = target.query.find(key); it != target.query.end() && !it->second.empty()) ids.push_back(it->second);
  }
  if (ids.size() < 2 || ids.size() > 20) {
    return ApiError(400, "bad_field", "compare: give 2 to 20 jobs (a=&b= or ids=A,B,...), got " + std::to_string(ids.size()));
  }
  std::vector<JobRecord> jobs;
  for (const std::string& id : ids) {
    auto record = store_.Get(id);
    if (!record) return ApiError(404, "unknown_job", "compare: no job '" + id + "'");
    if (record->state != JobState::kFinished || record->kind != "run") {
      return ApiError(409, "no_metrics", "compare: job '" + id + "' is a " + record->kind + " job, " +
                                             std::string(ToString(record->state)) + " (compare needs finished run jobs)");
    }
    jobs.push_back(std::move(*record));
  }
  return jobs;
}

}  // namespace servobench::server::http
