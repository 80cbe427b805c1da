// The routes of the dashboard (API and pages) and its login sessions. Lives
// on the I/O thread: Handle() is called there and answers there (at once,
// or later for writes and replays). No sockets here: http_server.cc owns the
// connections and hands each parsed request in.
#pragma once

#include <map>
#include <memory>
#include <set>
#include <string>
#include <variant>
#include <vector>

#include <utility>  // before Asio (Boost 1.74's awaitable.hpp)

#include <boost/asio.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include "http_util.h"
#include "replay.h"
#include "servobench/server/http/http_server.h"
#include "servobench/server/service/result_store.h"
#include "servobench/server/service/service.h"

namespace servobench::server::http {

using Request = boost::beast::http::request<boost::beast::http::string_body>;

class Dashboard {
 public:
  Dashboard(Service& service, const HttpOptions& options, boost::asio::ip::tcp::endpoint protocol_endpoint,
            bool login_required);
  void Stop();  // the replay thread

  // Every route; `respond` is called exactly once, on the I/O thread.
  void Handle(const Request& request, Respond respond);
  // Whether the request may see non-public routes (always on loopback
  // without login; else a session cookie or the bearer token).
  [[nodiscard]] bool Authorized(const Request& request) const;
  // The `jobs` event of the live stream: the active jobs now, as JSON text.
  [[nodiscard]] std::string ActiveJobsJson() const;

 private:
  // dashboard_api.cc
  void Api(const Request& request, const Target& target, const std::vector<std::string>& parts, Respond respond);
  Response ListJobs(const Target& target);
  Response GetJob(const std::string& job_id);
  Response GetMetrics(const std::string& job_id, bool csv);
  // The replayed flight of a run job: down-sampled series (JSON, CSV) or the full flight log (CSV).
  enum class SeriesFormat { kJson, kCsv, kFlightLog };
  void GetTimeSeries(const std::string& job_id, const Target& target, SeriesFormat format, Respond respond);
  Response Compare(const Target& target);
  void Submit(const std::string& body, Respond respond);
  void Resubmit(const std::string& job_id, Respond respond);
  void Cancel(const std::string& job_id, Respond respond);
  Response Login(const std::string& body);
  // pages.cc
  Response JobsPage(const Target& target);
  Response JobPage(const std::string& job_id);
  void PlotsFragment(const std::string& job_id, const Target& target, Respond respond);
  Response ComparePage(const Target& target);
  Response SubmitPage();
  Response LoginPage();

  // Shared helpers.
  nlohmann::json Summary(const JobRecord& record, const nlohmann::json& active) const;
  nlohmann::json ActiveById() const;  // job_id -> status object
  const std::set<std::string>& ControllersOf(const std::string& job_id);
  // The jobs of a compare (ids= comma list, or a= and b=): records, or an error response.
  std::variant<std::vector<JobRecord>, Response> CompareJobs(const Target& target) const;
  std::string Page(const std::string& title, const std::string& body) const;  // the layout

  Service& service_;
  const ResultStore& store_;
  HttpOptions options_;
  boost::asio::ip::tcp::endpoint protocol_endpoint_;
  bool login_required_;
  std::set<std::string> sessions_;  // login cookies
  std::map<std::string, std::set<std::string>> controllers_;  // job_id -> controller types (scenario parse cache)
  Replayer replayer_;
};

// A compare of finished run jobs as JSON (GET /api/compare): `same_scenario`
// (every scenario hash equal), `rows` (one per job, vehicle and segment) and,
// for the same scenario, `differences` of every numeric segment metric
// against the first job. Pure; tested on its own.
[[nodiscard]] nlohmann::json CompareJson(const std::vector<JobRecord>& jobs);

// /static/<name>: the embedded script and style sheet (assets.cc); the name
// is looked up in a fixed table, never used as a path. 404 for any other.
[[nodiscard]] Response StaticAsset(const std::string& name);

// The CSS class of a metrics status ("success", "not_settled", ...): good, warn or bad.
[[nodiscard]] std::string StatusClass(const std::string& status);

}  // namespace servobench::server::http
