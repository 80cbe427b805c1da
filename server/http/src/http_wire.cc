#include "http_wire.h"

#include <string>
#include <utility>

#include <boost/asio/error.hpp>

namespace servobench::server::http {

namespace bhttp = boost::beast::http;

std::optional<Response> UnreadableRequestResponse(boost::beast::error_code ec, const HttpOptions& options) {
  if (ec == bhttp::error::body_limit) {
    return ApiError(413, "bad_request", "request body over " + std::to_string(options.max_body_bytes) + " bytes");
  }
  if (ec == bhttp::error::header_limit) {
    return ApiError(431, "bad_request", "request header over " + std::to_string(options.max_header_bytes) + " bytes");
  }
  // A request not complete within the read timeout: beast has closed the socket already.
  if (ec == bhttp::error::end_of_stream || ec == boost::asio::error::eof || ec == boost::asio::error::operation_aborted ||
      ec == boost::asio::error::connection_reset) {
    return std::nullopt;
  }
  return ApiError(400, "bad_request", "bad HTTP request (" + ec.message() + ")");
}

WireResponse ToWire(Response r, const Request& request, bool may_keep_alive) {
  WireResponse res(static_cast<bhttp::status>(r.status), request.version() ? request.version() : 11);
  res.set(bhttp::field::server, "servobench-dashboard");
  res.set(bhttp::field::content_type, r.content_type);
  res.set("X-Content-Type-Options", "nosniff");
  res.set("X-Frame-Options", "DENY");
  res.set("Content-Security-Policy", "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'");
  res.set(bhttp::field::cache_control, "no-store");
  for (const auto& [k, v] : r.headers) res.set(k, v);
  res.body() = std::move(r.body);
  res.prepare_payload();
  if (request.method() == bhttp::verb::head) res.body().clear();
  res.keep_alive(may_keep_alive && request.keep_alive());
  return res;
}

}  // namespace servobench::server::http
