// The dashboard's HTTP on the wire, without a socket: what a connection
// answers to bytes Beast could not read as a request, and the Beast
// response (status, content type, security headers, length) a route's
// Response becomes. http_server.cc's connections send exactly these; the
// HTTP fuzz target (tests/fuzz/http_checks.cc) checks them.
#pragma once

#include <optional>

#include <boost/beast/core/error.hpp>
#include <boost/beast/http.hpp>

#include "http_util.h"
#include "servobench/server/http/http_server.h"

namespace servobench::server::http {

using Request = boost::beast::http::request<boost::beast::http::string_body>;
using WireResponse = boost::beast::http::response<boost::beast::http::string_body>;

// A read that failed with `ec`: 413 (body over the limit), 431 (headers
// over the limit) or 400 (anything else malformed), each with the JSON
// error body; nullopt when the connection is to be closed without a reply
// (the client left, or the read timed out).
[[nodiscard]] std::optional<Response> UnreadableRequestResponse(boost::beast::error_code ec, const HttpOptions& options);

// The response to `request` as it is sent: its status, content type and
// extra headers, the security headers every answer carries, Content-Length,
// no body for HEAD, and keep-alive when the request asked for it and
// `may_keep_alive`.
[[nodiscard]] WireResponse ToWire(Response r, const Request& request, bool may_keep_alive);

}  // namespace servobench::server::http
