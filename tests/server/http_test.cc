// The web dashboard (server/http) over loopback with real sockets: every
// API route, the pages, auth, CSRF checks, limits, escaping, live events.
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "files.h"
#include "http_client.h"
#include "servobench/server/http/http_server.h"
#include "servobench/estimation/flight_log.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/report/outputs.h"
#include "servobench/server/service/job.h"
#include "servobench/server/service/result_store.h"
#include "servobench/server/service/service.h"
#include "test_paths.h"
#include "../../server/http/src/http_util.h"
#include "../../server/http/src/svg.h"
#include "result_value.h"

namespace {

using nlohmann::json;
using servobench::server::HttpOptions;
using servobench::server::HttpServer;
using servobench::server::Service;
using servobench::server::ServiceOptions;
using servobench::testing::FreshDir;
using servobench::testing::Http;
using servobench::testing::HttpReply;
using servobench::testing::RawHttp;
using servobench::testing::ReadText;
namespace http = servobench::server::http;

std::string Scenario(const std::string& file) {
  return ReadText((servobench::testing::SourceDir() / "scenarios" / file).string());
}

// A Service and its dashboard on free ports, run on a thread; stopped (and
// the dashboard with it) by the destructor.
class Dashboard {
 public:
  explicit Dashboard(const std::string& name, ServiceOptions so = {}, HttpOptions ho = {}) {
    so.port = 0;
    so.workers = so.workers > 0 ? so.workers : 1;
    so.data_dir = FreshDir(name);
    ho.port = 0;
    service_ = std::make_unique<Service>(so);
    const auto started = service_->Start();
    EXPECT_TRUE(started.ok()) << started.error().message;
    http_ = std::make_unique<HttpServer>(*service_, ho);
    const auto http_started = http_->Start();
    EXPECT_TRUE(http_started.ok()) << http_started.error().message;
    thread_ = std::thread([this] { service_->Run(); });
  }
  ~Dashboard() {
    service_->Stop();
    thread_.join();
  }
  std::uint16_t port() const { return http_->port(); }

  HttpReply Get(const std::string& target, const std::map<std::string, std::string>& headers = {}) const {
    return Http(port(), "GET", target, "", headers);
  }
  HttpReply Post(const std::string& target, const json& body, const std::map<std::string, std::string>& headers = {}) const {
    return Http(port(), "POST", target, body.dump(), headers);
  }
  // Submits and returns the job id (a failed submit fails the test).
  std::string Submit(const std::string& yaml, const std::string& kind = "run", json options = json::object()) const {
    const HttpReply r = Post("/api/jobs", {{"scenario", yaml}, {"kind", kind}, {"options", options}});
    EXPECT_EQ(r.status, 202u) << r.body;
    return json::parse(r.body).value("job_id", "");
  }
  // Polls GET /api/jobs/ID until the job ended; its JSON. The 900 s bound
  // only keeps a hung job from hanging the suite: it is no timing check (a
  // job runs many times slower under ASan on a loaded 2-core machine).
  json WaitEnded(const std::string& id) const {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(900);
    json j;
    while (std::chrono::steady_clock::now() < deadline) {
      j = json::parse(Get("/api/jobs/" + id).body);
      const std::string state = j.value("state", "");
      if (state != "queued" && state != "running") return j;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ADD_FAILURE() << "job " << id << " did not end: " << j.dump();
    return j;
  }

 private:
  std::unique_ptr<Service> service_;
  std::unique_ptr<HttpServer> http_;
  std::thread thread_;
};

json Body(const HttpReply& r) { return json::parse(r.body, nullptr, false); }


// The first "KEY VALUE" in `text` with VALUE (up to the next space, comma,
// brace or newline) replaced. (No <regex>: GCC 12 warns inside it under the
// sanitizer trees' -O1.)
std::string ReplaceValue(std::string text, const std::string& key, const std::string& value) {
  const std::size_t at = text.find(key);
  if (at == std::string::npos) return text;
  const std::size_t from = at + key.size();
  const std::size_t to = text.find_first_of(" ,}\n", from);
  return text.replace(from, (to == std::string::npos ? text.size() : to) - from, value);
}

// The first line that starts with `prefix` replaced by `line`.
std::string ReplaceLine(std::string text, const std::string& prefix, const std::string& line) {
  std::size_t at = 0;
  if (text.rfind(prefix, 0) != 0) {
    at = text.find("\n" + prefix);
    if (at == std::string::npos) return text;
    ++at;  // past the newline
  }
  const std::size_t end = text.find('\n', at);
  return text.replace(at, (end == std::string::npos ? text.size() : end) - at, line);
}

TEST(HttpUtil, EscapingTargetsAndParameters) {
  EXPECT_EQ(http::HtmlEscape("<script>alert('x') & \"y\"</script>"),
            "&lt;script&gt;alert(&#39;x&#39;) &amp; &quot;y&quot;&lt;/script&gt;");
  EXPECT_EQ(http::UrlEncode("a b/ü"), "a%20b%2F%C3%BC");
  EXPECT_EQ(http::UrlDecode("a%20b+c").value(), "a b c");
  EXPECT_FALSE(http::UrlDecode("%4").has_value());
  EXPECT_FALSE(http::UrlDecode("%zz").has_value());
  const auto t = http::ParseTarget("/api/jobs?state=running&limit=5&id=a&id=b");
  ASSERT_TRUE(t.has_value());
  EXPECT_EQ(t->path, "/api/jobs");
  EXPECT_EQ(t->query.at("state"), "running");
  EXPECT_EQ(t->pairs.size(), 4u);
  EXPECT_FALSE(http::ParseTarget("api/jobs").has_value());
  EXPECT_EQ(http::SplitPath("//api/jobs/x/"), (std::vector<std::string>{"api", "jobs", "x"}));
  EXPECT_EQ(http::QueryInt({{"limit", "0"}}, "limit", 50, 1, 1000).error, "limit: must be an integer in [1, 1000], got '0'");
  EXPECT_EQ(http::QueryInt({}, "limit", 50, 1, 1000).value, 50);
  EXPECT_EQ(http::CookieValue("a=1; sb_session=abc; c=3", "sb_session"), "abc");
  EXPECT_TRUE(http::SecureEquals("token", "token"));
  EXPECT_FALSE(http::SecureEquals("token", "tokeN"));
  EXPECT_FALSE(http::SecureEquals("token", "token2"));
  EXPECT_EQ(http::HttpStatusOf("unknown_job"), 404u);
  EXPECT_EQ(http::HttpStatusOf("scenario_invalid"), 422u);
  EXPECT_EQ(http::NiceTicks(0.0, 10.0, 5), (std::vector<double>{0, 2, 4, 6, 8, 10}));
}

TEST(HttpUtil, SvgHasNoNonFiniteNumbersAndEscapesLabels) {
  http::PlotSpec p;
  p.title = "<b>t</b>";
  http::Series s;
  s.label = "x<y";
  s.color = "red";
  s.x = {0, 1, 2, 3};
  s.y = {1, std::nan(""), 3, 4};
  p.series.push_back(s);
  const std::string svg = http::LinePlot(p);
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  EXPECT_EQ(svg.find("<b>"), std::string::npos);
  EXPECT_NE(svg.find("x&lt;y"), std::string::npos);
  // The NaN splits the line in two polylines.
  EXPECT_EQ(std::count(svg.begin(), svg.end(), 'p') >= 2, true);
  EXPECT_NE(svg.find("<polyline"), svg.rfind("<polyline"));
}

TEST(HttpApi, SubmitRunMetricsTimeSeriesAndPages) {
  Dashboard d("http_run");
  const std::string id = d.Submit(Scenario("paper_sim.yaml"));
  const json job = d.WaitEnded(id);
  ASSERT_EQ(job["state"], "finished") << job.dump();
  EXPECT_EQ(job["scenario"], "paper_sim");
  EXPECT_EQ(job["scenario_sha256"], servobench::server::Sha256Hex(Scenario("paper_sim.yaml")));
  EXPECT_EQ(job["software_version"], std::string(servobench::server::kSoftwareVersion));
  EXPECT_EQ(job["scenario_yaml"], Scenario("paper_sim.yaml"));
  EXPECT_EQ(job["controllers"], json::array({"ibvs_mpc"}));

  // The stored metrics are those of a local run of the same scenario.
  const HttpReply metrics = d.Get("/api/jobs/" + id + "/metrics");
  ASSERT_EQ(metrics.status, 200u);
  EXPECT_EQ(metrics.Header("Content-Type"), "application/json");
  const auto check = servobench::server::CheckScenario(Scenario("paper_sim.yaml"), {});
  ASSERT_TRUE(check.scenario.has_value());
  EXPECT_EQ(servobench::server::DeterministicMetrics(Body(metrics)),
            servobench::server::DeterministicMetrics(
                servobench::testing::ValueOrFail(servobench::server::RunToMetrics(*check.scenario, {}))));

  const HttpReply csv = d.Get("/api/jobs/" + id + "/metrics.csv");
  ASSERT_EQ(csv.status, 200u);
  EXPECT_EQ(csv.body.rfind("vehicle,controller,segment,status", 0), 0u);
  EXPECT_NE(csv.body.find("uav0,ibvs_mpc,"), std::string::npos) << csv.body;

  const HttpReply ts = d.Get("/api/jobs/" + id + "/timeseries?vehicle=uav0");
  ASSERT_EQ(ts.status, 200u) << ts.body;
  const json series = Body(ts);
  ASSERT_GT(series["t_s"].size(), 10u);
  EXPECT_LE(series["t_s"].size(), 800u);
  EXPECT_EQ(series["t_s"].size(), series["v_W_mps"].size());
  EXPECT_EQ(series["t_s"].size(), series["feature_rms_px"].size());
  EXPECT_GT(series["solve_us_count"].get<int>(), 0);
  EXPECT_EQ(d.Get("/api/jobs/" + id + "/timeseries?vehicle=nope").status, 404u);

  // The flight-log download is the whole flight, every tick, as a local
  // run of the same scenario writes it (`servobench run --log`).
  const HttpReply log = d.Get("/api/jobs/" + id + "/flightlog.csv?vehicle=uav0");
  ASSERT_EQ(log.status, 200u) << log.body;
  EXPECT_EQ(log.Header("Content-Type"), "text/csv; charset=utf-8");
  const servobench::server::EpisodeRecording local =
      servobench::testing::ValueOrFail(servobench::server::RunEpisode(*check.scenario, {}));
  EXPECT_EQ(log.body, servobench::estimation::FormatFlightLogCsv(servobench::server::ToFlightLog(local.vehicles.at(0))));
  EXPECT_EQ(d.Get("/api/jobs/" + id + "/flightlog.csv?vehicle=nope").status, 404u);

  const HttpReply page = d.Get("/jobs/" + id);
  ASSERT_EQ(page.status, 200u);
  EXPECT_EQ(page.Header("Content-Type"), "text/html; charset=utf-8");
  EXPECT_NE(page.body.find("<table class=\"metrics\">"), std::string::npos);
  EXPECT_NE(page.body.find("class=\"state good\""), std::string::npos);  // converged segments
  EXPECT_NE(page.body.find("/api/jobs/" + id + "/metrics.csv"), std::string::npos);
  EXPECT_NE(page.body.find("/api/jobs/" + id + "/flightlog.csv?vehicle=uav0"), std::string::npos);
  const HttpReply plots = d.Get("/jobs/" + id + "/plots?vehicle=uav0");
  ASSERT_EQ(plots.status, 200u);
  EXPECT_EQ(std::count(plots.body.begin(), plots.body.end(), '<') > 100, true);
  for (const char* title : {"Feature error", "Velocity and reference x*", "Image-plane tracks", "MPC solve time"}) {
    EXPECT_NE(plots.body.find(title), std::string::npos) << title;
  }
  const HttpReply jobs = d.Get("/jobs");
  EXPECT_NE(jobs.body.find("data-job=\"" + id + "\""), std::string::npos);
}

TEST(HttpApi, SubmitErrorsAreTheProtocolsWithHttpStatuses) {
  Dashboard d("http_errors");
  const auto post_raw = [&](const std::string& body, std::map<std::string, std::string> h = {}) {
    return Http(d.port(), "POST", "/api/jobs", body, h);
  };
  HttpReply r = post_raw("{\"scenario\": ");
  EXPECT_EQ(r.status, 400u);
  EXPECT_EQ(Body(r)["code"], "bad_json");
  r = post_raw("{\"scenario\": \"a\", \"scenario\": \"b\"}");
  EXPECT_EQ(Body(r)["code"], "bad_json");
  EXPECT_EQ(Body(r)["message"], "duplicate key \"scenario\"");
  r = d.Post("/api/jobs", {{"scenario", "x"}, {"type", "status"}});
  EXPECT_EQ(r.status, 400u);
  EXPECT_EQ(Body(r)["code"], "unknown_field");
  r = d.Post("/api/jobs", {{"scenario", Scenario("paper_sim.yaml")}, {"sede", 1}});
  EXPECT_EQ(Body(r)["code"], "unknown_field");
  EXPECT_EQ(Body(r)["message"], "submit: unknown field \"sede\"");
  r = d.Post("/api/jobs", {{"scenario", Scenario("paper_sim.yaml")}, {"options", {{"seed", -1}}}});
  EXPECT_EQ(r.status, 400u);
  EXPECT_EQ(Body(r)["code"], "bad_field");
  EXPECT_EQ(Body(r)["message"].get<std::string>().rfind("submit.options.seed:", 0), 0u) << r.body;
  // The scenario loader's message, word for word.
  std::string bad = Scenario("paper_sim.yaml");
  bad = ReplaceValue(bad, "mass_kg: ", "-1");
  const auto expected = servobench::server::CheckScenario(bad, {});
  ASSERT_FALSE(expected.scenario.has_value());
  r = d.Post("/api/jobs", {{"scenario", bad}});
  EXPECT_EQ(r.status, 422u);
  EXPECT_EQ(Body(r)["code"], "scenario_invalid");
  EXPECT_EQ(Body(r)["message"], expected.error);
  // CSRF: JSON only, same origin only.
  r = post_raw("scenario=x", {{"Content-Type", "application/x-www-form-urlencoded"}});
  EXPECT_EQ(r.status, 415u);
  r = post_raw("{}", {{"Origin", "http://evil.example"}});
  EXPECT_EQ(r.status, 403u);
  // Oversize body: refused before it is read whole.
  const std::string huge(2u << 20, 'x');
  r = post_raw("{\"scenario\": \"" + huge + "\"}");
  EXPECT_EQ(r.status, 413u);
  EXPECT_EQ(d.Get("/api/jobs").status, 200u);  // the server is fine
}

TEST(HttpApi, BadIdsRoutesAndParameters) {
  Dashboard d("http_bad_ids");
  HttpReply r = d.Get("/api/jobs/j-999999-00000000");
  EXPECT_EQ(r.status, 404u);
  EXPECT_EQ(Body(r)["code"], "unknown_job");
  EXPECT_EQ(d.Get("/api/jobs/nope/metrics").status, 404u);
  EXPECT_EQ(d.Get("/api/jobs/nope/timeseries").status, 404u);
  r = d.Post("/api/jobs/nope/cancel", json::object());
  EXPECT_EQ(r.status, 404u);
  EXPECT_EQ(Body(r)["code"], "unknown_job");
  EXPECT_EQ(Body(r)["message"], "cancel.job_id: no job 'nope'");
  EXPECT_EQ(d.Post("/api/jobs/nope/resubmit", json::object()).status, 404u);
  r = d.Get("/api/jobs?state=bogus");
  EXPECT_EQ(r.status, 400u);
  EXPECT_NE(Body(r)["message"].get<std::string>().find("state: must be one of"), std::string::npos);
  EXPECT_EQ(Body(d.Get("/api/jobs?limit=0"))["message"], "limit: must be an integer in [1, 1000], got '0'");
  EXPECT_EQ(d.Get("/api/compare?a=x").status, 400u);
  EXPECT_EQ(d.Get("/api/nothing").status, 404u);
  EXPECT_EQ(Http(d.port(), "DELETE", "/api/jobs").status, 405u);
  EXPECT_EQ(d.Get("/jobs/nope").status, 404u);
  // Static files come from a fixed table, never from a path.
  r = d.Get("/static/app.js");
  EXPECT_EQ(r.status, 200u);
  EXPECT_EQ(r.Header("Content-Type"), "text/javascript; charset=utf-8");
  EXPECT_EQ(d.Get("/static/style.css").Header("Content-Type"), "text/css; charset=utf-8");
  EXPECT_EQ(d.Get("/static/..%2F..%2Fetc%2Fpasswd").status, 404u);
  EXPECT_EQ(d.Get("/static/../../etc/passwd").status, 404u);
  EXPECT_EQ(d.Get("/%zz").status, 400u);
  EXPECT_EQ(d.Get("/").status, 303u);
}

TEST(HttpApi, CancelCompareResubmitAndConcurrentReadsDuringARunningJob) {
  ServiceOptions so;
  so.workers = 2;
  Dashboard d("http_cancel", so);
  const std::string run = d.Submit(Scenario("paper_sim.yaml"));
  json mc_options = {{"trials", 400}};
  const std::string mc = d.Submit(Scenario("mc_robustness.yaml"), "montecarlo", mc_options);
  // 16 clients reading while the Monte Carlo job runs.
  std::atomic<int> ok{0}, total{0};
  std::vector<std::thread> readers;
  for (int c = 0; c < 16; ++c) {
    readers.emplace_back([&, c] {
      for (int i = 0; i < 10; ++i) {
        const HttpReply r = d.Get(c % 2 == 0 ? "/api/jobs" : "/jobs");
        ++total;
        if (r.status == 200u) ++ok;
      }
    });
  }
  for (auto& t : readers) t.join();
  EXPECT_EQ(ok.load(), total.load());
  const json listed = Body(d.Get("/api/jobs?state=running&kind=montecarlo"));
  ASSERT_EQ(listed["total"], 1) << listed.dump();
  EXPECT_GT(listed["jobs"][0]["progress"]["total"].get<int>(), 0);
  const HttpReply cancelled = d.Post("/api/jobs/" + mc + "/cancel", json::object());
  EXPECT_EQ(cancelled.status, 200u) << cancelled.body;
  EXPECT_EQ(d.WaitEnded(mc)["state"], "cancelled");
  const HttpReply again = d.Post("/api/jobs/" + mc + "/cancel", json::object());
  EXPECT_EQ(again.status, 400u);
  EXPECT_EQ(Body(again)["message"], "cancel.job_id: job '" + mc + "' already ended (cancelled)");

  ASSERT_EQ(d.WaitEnded(run)["state"], "finished");
  const HttpReply re = d.Post("/api/jobs/" + run + "/resubmit", json::object());
  ASSERT_EQ(re.status, 202u) << re.body;
  const std::string rerun = Body(re)["job_id"];
  ASSERT_EQ(d.WaitEnded(rerun)["state"], "finished");
  EXPECT_EQ(servobench::server::DeterministicMetrics(Body(d.Get("/api/jobs/" + run + "/metrics"))),
            servobench::server::DeterministicMetrics(Body(d.Get("/api/jobs/" + rerun + "/metrics"))));
  // Same scenario: per-segment differences, all zero for a deterministic rerun.
  const json c = Body(d.Get("/api/compare?a=" + run + "&b=" + rerun));
  ASSERT_TRUE(c["same_scenario"].get<bool>()) << c.dump();
  ASSERT_FALSE(c["differences"].empty());
  for (const json& diff : c["differences"]) {
    for (const auto& [name, m] : diff["metrics"].items()) {
      for (const json& delta : m["delta_vs_first"]) {
        if (delta.is_number()) {
          EXPECT_EQ(delta.get<double>(), 0.0) << name;
        }
      }
    }
  }
  EXPECT_NE(d.Get("/compare?ids=" + run + "," + rerun).body.find("Same scenario"), std::string::npos);
  EXPECT_EQ(d.Get("/api/compare?a=" + run + "&b=" + mc).status, 409u);  // not a finished run job
}

TEST(HttpPages, ScenarioNamesAreEscaped) {
  Dashboard d("http_xss");
  std::string yaml = Scenario("paper_sim.yaml");
  yaml = ReplaceLine(yaml, "name: ", "name: \"<script>alert(1)</script>\"");
  const std::string id = d.Submit(yaml);
  ASSERT_EQ(d.WaitEnded(id)["state"], "finished");
  for (const std::string& target : {std::string("/jobs"), "/jobs/" + id, "/compare?ids=" + id + "," + id}) {
    const HttpReply page = d.Get(target);
    EXPECT_EQ(page.body.find("<script>alert(1)"), std::string::npos) << target;
    if (target.rfind("/compare", 0) != 0) {  // the same-scenario table names jobs, not scenarios
      EXPECT_NE(page.body.find("&lt;script&gt;alert(1)&lt;/script&gt;"), std::string::npos) << target;
    }
  }
  const HttpReply page = d.Get("/jobs/" + id);
  EXPECT_NE(page.Header("Content-Security-Policy").find("default-src 'self'"), std::string::npos);
  EXPECT_EQ(page.Header("X-Content-Type-Options"), "nosniff");
}

TEST(HttpPages, MonteCarloJobPage) {
  Dashboard d("http_mc");
  // 2 trials x 6 variants: the page needs a summary, not statistics.
  const std::string mc = d.Submit(Scenario("mc_robustness.yaml"), "montecarlo", {{"trials", 2}});
  ASSERT_EQ(d.WaitEnded(mc)["state"], "finished");
  const HttpReply page = d.Get("/jobs/" + mc);
  ASSERT_EQ(page.status, 200u);
  EXPECT_NE(page.body.find("Monte Carlo job"), std::string::npos);
  EXPECT_NE(page.body.find("95% interval"), std::string::npos);
  EXPECT_NE(page.body.find("Settle time"), std::string::npos);
  EXPECT_NE(page.body.find("--trial "), std::string::npos);  // a replay command line
  EXPECT_EQ(d.Get("/api/jobs/" + mc + "/timeseries").status, 409u);
  EXPECT_EQ(d.Get("/api/jobs/" + mc + "/metrics.csv").status, 409u);
  EXPECT_EQ(Body(d.Get("/api/jobs?kind=montecarlo"))["total"], 1);
  EXPECT_EQ(Body(d.Get("/api/jobs?kind=run"))["total"], 0);
}

TEST(HttpLive, EventStreamSendsTheActiveJobs) {
  Dashboard d("http_sse");
  const std::string mc = d.Submit(Scenario("mc_robustness.yaml"), "montecarlo", {{"trials", 200}});
  bool closed = false;
  const std::string stream = RawHttp(d.port(), "GET /api/events HTTP/1.1\r\nHost: x\r\n\r\n", 2.5, &closed);
  EXPECT_FALSE(closed);
  EXPECT_EQ(stream.rfind("HTTP/1.1 200 OK\r\nContent-Type: text/event-stream", 0), 0u) << stream;
  // The first snapshot at once, then one per second: at least two.
  std::size_t events = 0;
  for (std::size_t at = stream.find("event: jobs"); at != std::string::npos; at = stream.find("event: jobs", at + 1)) ++events;
  EXPECT_GE(events, 2u) << stream;
  EXPECT_NE(stream.find(mc), std::string::npos);
  EXPECT_EQ(d.Post("/api/jobs/" + mc + "/cancel", json::object()).status, 200u);
}

TEST(HttpLimits, HeaderLimitMalformedRequestsAndSlowClients) {
  HttpOptions ho;
  ho.read_timeout_s = 0.5;
  Dashboard d("http_limits", {}, ho);
  bool closed = false;
  std::string reply = RawHttp(d.port(), "GET /jobs HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(20000, 'a') + "\r\n\r\n", 5, &closed);
  EXPECT_EQ(reply.rfind("HTTP/1.1 431", 0), 0u) << reply.substr(0, 80);
  EXPECT_TRUE(closed);
  reply = RawHttp(d.port(), "NOT HTTP AT ALL\r\n\r\n", 5, &closed);
  EXPECT_EQ(reply.rfind("HTTP/1.1 400", 0), 0u) << reply.substr(0, 80);
  EXPECT_TRUE(closed);
  // Half a request, then silence: the connection is closed after the read timeout.
  const auto start = std::chrono::steady_clock::now();
  reply = RawHttp(d.port(), "GET /jobs HTTP/1.1\r\nHo", 10, &closed);
  EXPECT_TRUE(closed);
  EXPECT_EQ(reply, "");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
}

TEST(HttpAuth, NonLoopbackNeedsTheTokenCookieOrBearer) {
  {
    ServiceOptions so;
    so.port = 0;
    so.data_dir = FreshDir("http_auth_none");
    Service service(so);
    ASSERT_TRUE(service.Start().ok());
    HttpOptions ho;
    ho.listen_address = "0.0.0.0";
    ho.port = 0;
    HttpServer server(service, ho);
    const auto started = server.Start();
    ASSERT_FALSE(started.ok());
    EXPECT_EQ(started.error().message, "--http 0.0.0.0: a non-loopback address needs the server token (--token-file)");
  }
  ServiceOptions so;
  so.token = "s3cret";
  HttpOptions ho;
  ho.listen_address = "0.0.0.0";
  Dashboard d("http_auth", so, ho);
  HttpReply r = d.Get("/api/jobs");
  EXPECT_EQ(r.status, 401u);
  EXPECT_EQ(Body(r)["code"], "unauthorized");
  EXPECT_EQ(d.Get("/api/jobs", {{"Authorization", "Bearer wrong"}}).status, 401u);
  EXPECT_EQ(d.Get("/api/jobs", {{"Authorization", "Bearer s3cret"}}).status, 200u);
  EXPECT_EQ(d.Post("/api/jobs", {{"scenario", "x"}}).status, 401u);
  r = d.Get("/jobs");
  EXPECT_EQ(r.status, 303u);
  EXPECT_EQ(r.Header("Location"), "/login");
  EXPECT_EQ(d.Get("/login").status, 200u);
  EXPECT_EQ(d.Get("/static/app.js").status, 200u);
  EXPECT_EQ(d.Get("/jobs", {{"Cookie", "sb_session=guessed"}}).status, 303u);
  EXPECT_EQ(d.Post("/login", {{"token", "wrong"}}).status, 401u);
  r = d.Post("/login", {{"token", "s3cret"}});
  ASSERT_EQ(r.status, 200u);
  const std::string cookie = r.Header("Set-Cookie");
  EXPECT_NE(cookie.find("HttpOnly"), std::string::npos);
  EXPECT_NE(cookie.find("SameSite=Strict"), std::string::npos);
  const std::string session = cookie.substr(0, cookie.find(';'));
  EXPECT_EQ(d.Get("/jobs", {{"Cookie", session}}).status, 200u);
  EXPECT_EQ(d.Get("/api/jobs", {{"Cookie", session}}).status, 200u);
  // The event stream needs it too.
  bool closed = false;
  const std::string stream = RawHttp(d.port(), "GET /api/events HTTP/1.1\r\nHost: x\r\n\r\n", 1.0, &closed);
  EXPECT_EQ(stream.rfind("HTTP/1.1 401", 0), 0u) << stream.substr(0, 60);
  // Submitting through the dashboard works with the token (its loopback protocol call sends it).
  r = d.Post("/api/jobs", {{"scenario", Scenario("paper_sim.yaml")}}, {{"Authorization", "Bearer s3cret"}});
  EXPECT_EQ(r.status, 202u) << r.body;
}

}  // namespace
