// Small pieces of the dashboard's HTTP handling that need no socket: the
// response value the routes build, HTML escaping, URL decoding, query
// strings. Pure functions (tested in tests/server/http_test.cc).
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace servobench::server::http {

struct Response {
  unsigned status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  // extra ones (Set-Cookie, Location, ...)
};
using Respond = std::function<void(Response)>;

// application/json; the body is the JSON (invalid UTF-8 replaced).
[[nodiscard]] Response JsonResponse(unsigned status, const nlohmann::json& body);
// {"code": code, "message": message}: the protocol's error codes, and a few
// of HTTP's own (not_found, method_not_allowed, unauthorized, forbidden).
[[nodiscard]] Response ApiError(unsigned status, std::string_view code, std::string_view message);
[[nodiscard]] Response HtmlResponse(unsigned status, std::string body);
// The HTTP status of a protocol error code (bad_field -> 400, unknown_job -> 404, ...).
[[nodiscard]] unsigned HttpStatusOf(std::string_view protocol_code);

// &, <, >, ", ' as entities: safe in element content and quoted attributes.
[[nodiscard]] std::string HtmlEscape(std::string_view text);
// Percent-encoding of everything but unreserved characters (RFC 3986).
[[nodiscard]] std::string UrlEncode(std::string_view text);
// %XX and '+' (space) decoded; nullopt for a malformed escape.
[[nodiscard]] std::optional<std::string> UrlDecode(std::string_view text);

struct Target {
  std::string path;                           // decoded, without the query
  std::map<std::string, std::string> query;   // decoded; a repeated key keeps its last value
  std::vector<std::pair<std::string, std::string>> pairs;  // all of them, in order (repeated keys)
};
// "/api/jobs?state=running&limit=5"; nullopt for a malformed escape or a path
// that does not start with '/'.
[[nodiscard]] std::optional<Target> ParseTarget(std::string_view target);
// The path split at '/', empty parts dropped: "/api/jobs/j-1" -> {"api", "jobs", "j-1"}.
[[nodiscard]] std::vector<std::string> SplitPath(std::string_view path);

// An integer query parameter in [lo, hi], `fallback` when absent; an Error
// message naming the parameter and the range otherwise.
struct IntParam {
  long long value = 0;
  std::string error;  // empty: ok
};
[[nodiscard]] IntParam QueryInt(const std::map<std::string, std::string>& query, const std::string& name,
                                long long fallback, long long lo, long long hi);

// The value of cookie `name` in a Cookie header, empty when absent.
[[nodiscard]] std::string CookieValue(std::string_view cookie_header, std::string_view name);

// Constant-time string comparison (tokens).
[[nodiscard]] bool SecureEquals(std::string_view a, std::string_view b);

}  // namespace servobench::server::http
