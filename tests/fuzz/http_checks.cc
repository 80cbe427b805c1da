#include "http_checks.h"

#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <initializer_list>
#include <filesystem>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <utility>  // before Asio (Boost 1.74's awaitable.hpp)

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include "../../server/http/src/dashboard.h"
#include "../../server/http/src/http_wire.h"
#include "servobench/server/scenario/scenario.h"
#include "servobench/server/service/job.h"
#include "servobench/server/service/result_store.h"
#include "servobench/server/service/service.h"

namespace servobench::fuzz {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace bhttp = beast::http;
using server::http::Dashboard;
using server::http::Request;
using server::http::Response;
using server::http::WireResponse;

constexpr std::string_view kToken = "fuzz-token-7f3a";
constexpr std::string_view kFinishedJob = "j-000001-f0220001";
constexpr std::string_view kFailedJob = "j-000002-f0220002";
constexpr std::string_view kScenarioName = "fuzz_stored_scenario";
constexpr std::string_view kScenarioYaml =
    "name: fuzz_stored_scenario\nseed: 4\ntargets:\n  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}\n"
    "vehicles:\n  - name: v0\n    body: {mass_kg: 1.5}\n    mission:\n      - {duration_s: 0.3, goal: {distance_m: 1.3}}\n";
constexpr int kMaxRequestsPerInput = 4;
constexpr auto kAnswerTimeout = std::chrono::seconds(20);

// The store the dashboards read: a finished run job with its real metrics, and a failed one.
Status SeedStore(const std::filesystem::path& dir) {
  auto store = server::ResultStore::Open(dir);
  if (!store) return store.error();
  const server::ScenarioLoad load = server::ParseScenario(std::string(kScenarioYaml));
  if (!load.scenario) return Error("the harness scenario does not load: " + load.error);
  const Result<nlohmann::json> metrics = server::RunToMetrics(*load.scenario, {});
  if (!metrics) return Error("the harness scenario does not fly: " + metrics.error().message);
  for (const std::string_view id : {kFinishedJob, kFailedJob}) {
    server::JobRecord r;
    r.job_id = id;
    r.kind = "run";
    r.scenario_name = kScenarioName;
    r.scenario_yaml = kScenarioYaml;
    r.software_version = std::string(server::kSoftwareVersion);
    r.options_json = R"({"detach":true})";
    r.client = "fuzz";
    r.detached = true;
    r.submitted_unix_ms = 1;
    if (Status s = (*store)->Insert(r); !s) return s;
  }
  if (Status s = (*store)->Finish(std::string(kFinishedJob), server::JobState::kFinished, metrics->dump(), "", 2); !s) {
    return s;
  }
  return (*store)->Finish(std::string(kFailedJob), server::JobState::kFailed, "", "failed by the fuzz harness", 2);
}

// One service (never Run(): the check runs its io_context) and two dashboards on it.
struct Harness {
  std::filesystem::path dir;
  std::unique_ptr<server::Service> service;
  std::unique_ptr<asio::ip::tcp::acceptor> refuser;  // bound, never listening: writes are refused at once
  server::HttpOptions options;
  std::unique_ptr<Dashboard> open;   // loopback: no login
  std::unique_ptr<Dashboard> login;  // the token is required
  std::set<std::string> sessions;    // session cookies `login` issued
  std::string error;                 // set when the harness could not start
};

Harness* MakeHarness() {
  auto* h = new Harness();  // lives to the end of the process (threads run on it)
  char dir_template[] = "/tmp/servobench-fuzz-http-XXXXXX";
  if (mkdtemp(dir_template) == nullptr) {
    h->error = "mkdtemp failed";
    return h;
  }
  h->dir = dir_template;
  if (Status seeded = SeedStore(h->dir); !seeded) {
    h->error = "seeding the store: " + seeded.error().message;
    return h;
  }
  server::ServiceOptions so;
  so.port = 0;
  so.workers = 1;
  so.data_dir = h->dir;
  so.token = std::string(kToken);
  h->service = std::make_unique<server::Service>(so);
  if (Status started = h->service->Start(); !started) {
    h->error = "starting the service: " + started.error().message;
    return h;
  }
  asio::io_context& io = h->service->io_context();
  h->refuser = std::make_unique<asio::ip::tcp::acceptor>(io);
  h->refuser->open(asio::ip::tcp::v4());
  h->refuser->bind({asio::ip::address_v4::loopback(), 0});
  h->options.max_body_bytes = so.limits.max_scenario_bytes + (64u << 10);  // as HttpServer::Start
  const asio::ip::tcp::endpoint nowhere = h->refuser->local_endpoint();
  h->open = std::make_unique<Dashboard>(*h->service, h->options, nowhere, false);
  h->login = std::make_unique<Dashboard>(*h->service, h->options, nowhere, true);
  return h;
}

Harness& TheHarness() {
  static Harness* h = MakeHarness();
  static const bool cleanup = [] {
    return std::atexit([] {
             std::error_code ec;
             if (!TheHarness().dir.empty()) std::filesystem::remove_all(TheHarness().dir, ec);
           }) == 0;
  }();
  static_cast<void>(cleanup);
  return *h;
}

std::vector<std::string> PathParts(std::string_view path) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t slash = std::min(path.find('/', start), path.size());
    if (slash > start) parts.emplace_back(path.substr(start, slash - start));
    start = slash + 1;
  }
  return parts;
}

bool IsStoredJob(const std::string& id) { return id == kFinishedJob || id == kFailedJob; }

// The paths the dashboard may answer 200 for (decoded, empty segments dropped).
bool DashboardPath(const std::vector<std::string>& p) {
  const auto is = [&](std::size_t i, std::initializer_list<std::string_view> names) {
    if (i >= p.size()) return false;
    for (const std::string_view n : names) {
      if (p[i] == n) return true;
    }
    return false;
  };
  if (p.size() == 1) return is(0, {"login", "jobs", "compare", "submit"});
  if (p.size() == 2 && p[0] == "static") return is(1, {"app.js", "style.css"});
  if (p.size() == 2 && p[0] == "jobs") return IsStoredJob(p[1]);
  if (p.size() == 3 && p[0] == "jobs") return IsStoredJob(p[1]) && p[2] == "plots";
  if (p.size() == 2 && p[0] == "api") return is(1, {"jobs", "compare", "events"});
  if (p.size() == 3 && p[0] == "api" && p[1] == "jobs") return IsStoredJob(p[2]);
  if (p.size() == 4 && p[0] == "api" && p[1] == "jobs") {
    return IsStoredJob(p[2]) && is(3, {"metrics", "metrics.csv", "timeseries", "timeseries.csv", "flightlog.csv", "scenario.yaml"});
  }
  return false;
}

// Whether the request carries a credential of the login dashboard: the
// bearer token or a session cookie it issued (any header of the kind).
bool Authenticated(const Harness& h, const Request& request) {
  for (const auto& field : request) {
    const std::string_view value(field.value().data(), field.value().size());
    if (field.name() == bhttp::field::authorization && value == "Bearer " + std::string(kToken)) return true;
    if (field.name() == bhttp::field::cookie) {
      for (const std::string& s : h.sessions) {
        if (value.find(s) != std::string_view::npos) return true;
      }
    }
  }
  return false;
}

// The answer as sent, read back by Beast: a complete response with a
// status, a content type and a body of its Content-Length.
CheckResult CheckWire(const WireResponse& wire, bool head) {
  std::ostringstream text;
  text << wire;
  const std::string bytes = text.str();
  bhttp::response_parser<bhttp::string_body> parser;
  parser.skip(head);
  parser.eager(true);
  beast::error_code ec;
  std::size_t used = 0;
  while (!ec && !parser.is_done() && used < bytes.size()) {
    used += parser.put(asio::buffer(bytes.data() + used, bytes.size() - used), ec);
  }
  if (!parser.is_done() && !ec && !parser.got_some()) return "the answer is empty";
  if (!parser.is_done() && !ec) parser.put_eof(ec);
  if (ec || !parser.is_done()) return "the answer is not a complete HTTP response (" + ec.message() + "): " + bytes.substr(0, 200);
  const auto& m = parser.get();
  const unsigned status = m.result_int();
  if (status < 100 || status > 599) return "status " + std::to_string(status);
  if (m[bhttp::field::content_type].empty()) return "an answer without Content-Type: " + bytes.substr(0, 200);
  if (!head && m.has_content_length() && std::to_string(m.body().size()) != m[bhttp::field::content_length]) {
    return "Content-Length differs from the body";
  }
  return std::nullopt;
}

// Handle() answers at once or, for writes and replays, later on the io_context.
std::optional<Response> Answer(Harness& h, Dashboard& d, const Request& request) {
  auto answer = std::make_shared<std::optional<Response>>();
  d.Handle(request, [answer](Response r) { *answer = std::move(r); });
  asio::io_context& io = h.service->io_context();
  const auto deadline = std::chrono::steady_clock::now() + kAnswerTimeout;
  while (!answer->has_value() && std::chrono::steady_clock::now() < deadline) {
    if (io.stopped()) io.restart();
    io.run_one_for(std::chrono::milliseconds(50));
  }
  return *answer;
}

CheckResult CheckAnswer(Harness& h, bool login, const Request& request, const Response& r, bool* keep_alive) {
  const WireResponse wire = server::http::ToWire(r, request, true);
  *keep_alive = wire.keep_alive();
  if (auto bad = CheckWire(wire, request.method() == bhttp::verb::head)) return bad;
  const std::string target(request.target());
  const auto parsed = server::http::ParseTarget(target);
  const std::vector<std::string> parts = parsed ? PathParts(parsed->path) : std::vector<std::string>{};
  if (r.status == 200 && (!parsed || !DashboardPath(parts))) return "200 for a path outside the dashboard's: " + target;
  if (!login) return std::nullopt;
  for (const auto& [k, v] : r.headers) {
    if (k == "Set-Cookie" && v.rfind("sb_session=", 0) == 0) h.sessions.insert(v.substr(11, v.find(';') - 11));
  }
  if (Authenticated(h, request)) return std::nullopt;
  const bool is_public = !parts.empty() && (parts[0] == "static" || (parts.size() == 1 && parts[0] == "login"));
  if (r.status == 200 && !is_public) return "200 without a credential: " + target;
  for (const std::string_view secret : {kFinishedJob, kFailedJob, kScenarioName}) {
    if (r.body.find(secret) != std::string::npos) return "stored data without a credential (" + std::string(secret) + "): " + target;
  }
  return std::nullopt;
}

// The bytes of one connection to one dashboard.
CheckResult CheckConnection(Harness& h, Dashboard& d, bool login, std::string_view input) {
  std::string_view rest = input;
  for (int i = 0; i < kMaxRequestsPerInput && !rest.empty(); ++i) {
    bhttp::request_parser<bhttp::string_body> parser;
    parser.header_limit(static_cast<std::uint32_t>(h.options.max_header_bytes));
    parser.body_limit(h.options.max_body_bytes);
    parser.eager(true);
    beast::error_code ec;
    std::size_t used = 0;
    while (!ec && !parser.is_done() && used < rest.size()) {
      const std::size_t n = parser.put(asio::buffer(rest.data() + used, rest.size() - used), ec);
      used += n;
      if (ec == bhttp::error::need_more) {
        if (n == 0) break;
        ec = {};
      }
    }
    if (ec == bhttp::error::need_more) ec = {};
    if (!ec && !parser.is_done()) return std::nullopt;  // incomplete: the server waits for the rest (and times out)
    if (ec) {
      const std::optional<Response> refused = server::http::UnreadableRequestResponse(ec, h.options);
      if (!refused) return std::nullopt;
      bool keep = false;
      return CheckAnswer(h, login, Request{}, *refused, &keep);
    }
    const Request request = parser.release();
    rest = rest.substr(used);
    if (request.method() == bhttp::verb::get && request.target() == "/api/events" && d.Authorized(request)) {
      if (login && !Authenticated(h, request)) return "the event stream without a credential";
      return std::nullopt;  // the connection is a stream from here
    }
    const std::optional<Response> r = Answer(h, d, request);
    if (!r) return "no answer to " + std::string(request.method_string()) + " " + std::string(request.target());
    bool keep = false;
    if (auto bad = CheckAnswer(h, login, request, *r, &keep)) return bad;
    if (!keep) return std::nullopt;
  }
  return std::nullopt;
}

}  // namespace

CheckResult CheckHttp(std::string_view input) {
  Harness& h = TheHarness();
  if (!h.error.empty()) return "the HTTP fuzz harness did not start: " + h.error;
  if (auto bad = CheckConnection(h, *h.open, false, input)) return "loopback dashboard: " + *bad;
  if (auto bad = CheckConnection(h, *h.login, true, input)) return "token dashboard: " + *bad;
  return std::nullopt;
}

}  // namespace servobench::fuzz
