// The web dashboard of servobench-server (`--http ADDR:PORT`): a JSON REST
// API that mirrors the line protocol and server-rendered HTML pages, served
// with Boost.Beast on the service's own io_context and result store
// (docs/service.md, "Web dashboard").
//
// Reads (job lists, a job, its metrics, comparisons) go to the result store
// and the service's snapshot of active jobs. Writes (submit, cancel,
// resubmit) go through the line protocol itself: the dashboard opens a
// loopback connection to its own server per write, so a web submit gets the
// protocol's validation and its error codes and messages word for word, and
// is stored and scheduled like any client's job (detached: it outlives the
// HTTP request).
//
// Time series for plots are not stored: runs are deterministic, so the
// dashboard replays a finished run job's stored scenario and seed on a
// thread of its own (one at a time, results cached) and down-samples it.
//
// Security: on loopback no login is needed. Any other address requires the
// server's token (--token-file): a login page exchanges it for a session
// cookie (HttpOnly, SameSite=Strict), or API clients send
// `Authorization: Bearer <token>`. Every POST must be JSON
// (Content-Type: application/json) and, when the browser sends Origin, come
// from this server's own origin (CSRF). Request header and body sizes are
// capped, a request must arrive within the read timeout, and every string
// from a scenario or a client is escaped in HTML.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "servobench/common/result.h"

namespace servobench::server {

class Service;

struct HttpOptions {
  std::string listen_address = "127.0.0.1";
  std::uint16_t port = 8080;                  // 0: any free port (HttpServer::port())
  std::size_t max_header_bytes = 16u << 10;   // request line + headers
  std::size_t max_body_bytes = 0;             // 0: the scenario limit + 64 KiB of JSON around it
  double read_timeout_s = 30.0;               // a request must be complete this long after its first byte
  int max_connections = 512;                  // HTTP connections at once (SSE streams included)
  int replay_cache_jobs = 8;                  // time series kept in memory
};

class HttpServer {
 public:
  // `service` must be started and outlive this; Start() before service.Run().
  HttpServer(Service& service, const HttpOptions& options);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds and starts accepting on the service's io_context. Errors name the
  // option: a bad address, the port in use, a non-loopback address on a
  // server without a token.
  Status Start();
  [[nodiscard]] std::uint16_t port() const;

  class Impl;

 private:
  std::shared_ptr<Impl> impl_;
};

}  // namespace servobench::server
