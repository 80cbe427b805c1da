// The dashboard's HTTP connections (Boost.Beast) on the service's
// io_context: read one request within the limits, hand it to the
// Dashboard, write the response; /api/events is a Server-Sent Events stream
// fed by one timer for all its subscribers.
#include "servobench/server/http/http_server.h"

#include <chrono>
#include <deque>
#include <map>
#include <optional>

#include <utility>  // before Asio (Boost 1.74's awaitable.hpp)

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include "dashboard.h"
#include "http_wire.h"
#include "servobench/server/service/service.h"

namespace servobench::server {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace bhttp = beast::http;
using tcp = asio::ip::tcp;

namespace {
constexpr auto kEventPeriod = std::chrono::seconds(1);
constexpr std::size_t kMaxUnsentEventBytes = 1u << 20;  // an SSE client that reads nothing is dropped
}  // namespace

class HttpServer::Impl : public std::enable_shared_from_this<HttpServer::Impl> {
 public:
  Impl(Service& service, const HttpOptions& options)
      : service_(service), options_(options), acceptor_(service.io_context()), events_timer_(service.io_context()) {}

  Status Start();
  void Shutdown();
  std::uint16_t port() const { return port_; }

  class Connection;
  void Subscribe(std::uint64_t id, const std::shared_ptr<Connection>& c);
  void Forget(std::uint64_t id) {
    connections_.erase(id);
    subscribers_.erase(id);
  }

  Service& service_;
  HttpOptions options_;
  tcp::acceptor acceptor_;
  asio::steady_timer events_timer_;
  bool events_armed_ = false;
  std::uint16_t port_ = 0;
  bool stopping_ = false;
  std::unique_ptr<http::Dashboard> dashboard_;
  std::uint64_t next_id_ = 1;
  std::map<std::uint64_t, std::weak_ptr<Connection>> connections_;
  std::map<std::uint64_t, std::shared_ptr<Connection>> subscribers_;  // SSE streams (they own their connection)

 private:
  void Accept();
  void ArmEvents();
  void Tick();
};

class HttpServer::Impl::Connection : public std::enable_shared_from_this<Connection> {
 public:
  Connection(std::shared_ptr<Impl> server, tcp::socket socket, std::uint64_t id)
      : server_(std::move(server)), stream_(std::move(socket)), id_(id) {}

  void Start() { Read(); }
  void Close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.close();
  }
  // SSE: queue an event; false when the client has too much unread.
  bool SendEvent(const std::string& event) {
    if (unsent_bytes_ > kMaxUnsentEventBytes) return false;
    unsent_bytes_ += event.size();
    out_.push_back(event);
    if (out_.size() == 1) WriteEvents();
    return true;
  }

 private:
  void Read() {
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(server_->options_.max_header_bytes));
    parser_->body_limit(server_->options_.max_body_bytes);
    stream_.expires_after(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(server_->options_.read_timeout_s)));
    bhttp::async_read(stream_, buffer_, *parser_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->OnRead(ec);
    });
  }

  void OnRead(beast::error_code ec) {
    if (ec) {
      if (server_->stopping_) return Finish();
      std::optional<http::Response> reply = http::UnreadableRequestResponse(ec, server_->options_);
      if (!reply) return Finish();
      close_after_ = true;
      return Write(std::move(*reply));
    }
    request_ = parser_->release();
    stream_.expires_never();
    if (request_.method() == bhttp::verb::get && request_.target() == "/api/events" &&
        server_->dashboard_->Authorized(request_)) {
      return StartEvents();
    }
    server_->dashboard_->Handle(request_, [self = shared_from_this()](http::Response r) { self->Write(std::move(r)); });
  }

  void Write(http::Response r) {
    auto res = std::make_shared<http::WireResponse>(http::ToWire(std::move(r), request_, !close_after_));
    const bool keep = res->keep_alive();
    bhttp::async_write(stream_, *res, [self = shared_from_this(), res, keep](beast::error_code ec, std::size_t) {
      if (ec || !keep) return self->Finish();
      self->Read();
    });
  }

  void StartEvents() {
    server_->Subscribe(id_, shared_from_this());
    // Nothing more is read from an event stream but its end (the client leaving).
    stream_.socket().async_wait(tcp::socket::wait_read, [self = shared_from_this()](beast::error_code) { self->Finish(); });
    SendEvent("HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n"
              "X-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\nretry: 2000\n\nevent: jobs\ndata: " +
              server_->dashboard_->ActiveJobsJson() + "\n\n");
  }

  void WriteEvents() {
    asio::async_write(stream_.socket(), asio::buffer(out_.front()),
                      [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                        if (ec) return self->Finish();
                        self->unsent_bytes_ -= n;
                        self->out_.pop_front();
                        if (!self->out_.empty()) self->WriteEvents();
                      });
  }

  void Finish() {
    if (finished_) return;
    finished_ = true;
    Close();
    server_->Forget(id_);
  }

  std::shared_ptr<Impl> server_;
  beast::tcp_stream stream_;
  std::uint64_t id_;
  beast::flat_buffer buffer_;  // headers are capped by the parser's header_limit, bodies by its body_limit
  std::optional<bhttp::request_parser<bhttp::string_body>> parser_;
  http::Request request_;
  bool close_after_ = false;
  bool finished_ = false;
  std::deque<std::string> out_;
  std::size_t unsent_bytes_ = 0;
};

Status HttpServer::Impl::Start() {
  if (options_.max_body_bytes == 0) options_.max_body_bytes = service_.options().limits.max_scenario_bytes + (64u << 10);
  const bool login = !IsLoopbackAddress(options_.listen_address);
  if (login && service_.options().token.empty()) {
    return Error("--http " + options_.listen_address + ": a non-loopback address needs the server token (--token-file)");
  }
  boost::system::error_code ec;
  const std::string host = options_.listen_address == "localhost" ? "127.0.0.1" : options_.listen_address;
  const auto address = asio::ip::make_address(host, ec);
  if (ec) return Error("--http " + options_.listen_address + ": not an IP address (" + ec.message() + ")");
  const tcp::endpoint endpoint(address, options_.port);
  acceptor_.open(endpoint.protocol(), ec);
  if (!ec) acceptor_.set_option(tcp::acceptor::reuse_address(true), ec);
  if (!ec) acceptor_.bind(endpoint, ec);
  if (!ec) acceptor_.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) return Error("--http " + options_.listen_address + ":" + std::to_string(options_.port) + ": " + ec.message());
  port_ = acceptor_.local_endpoint().port();
  // The protocol listener this dashboard writes through (a wildcard address is reached on loopback).
  std::string proto_host = service_.options().listen_address;
  if (proto_host == "0.0.0.0" || proto_host == "localhost") proto_host = "127.0.0.1";
  if (proto_host == "::") proto_host = "::1";
  const tcp::endpoint protocol(asio::ip::make_address(proto_host, ec), service_.port());
  if (ec) return Error("--listen " + proto_host + ": not an IP address");
  dashboard_ = std::make_unique<http::Dashboard>(service_, options_, protocol, login);
  service_.OnShutdown([self = shared_from_this()] { self->Shutdown(); });
  Accept();
  return {};
}

void HttpServer::Impl::Accept() {
  acceptor_.async_accept([self = shared_from_this()](boost::system::error_code ec, tcp::socket socket) {
    if (ec || self->stopping_) return;
    if (static_cast<int>(self->connections_.size()) >= self->options_.max_connections) {
      socket.close(ec);  // over the limit: refused at once
    } else {
      const std::uint64_t id = self->next_id_++;
      auto c = std::make_shared<Connection>(self, std::move(socket), id);
      self->connections_[id] = c;
      c->Start();
    }
    self->Accept();
  });
}

void HttpServer::Impl::Subscribe(std::uint64_t id, const std::shared_ptr<Connection>& c) {
  subscribers_[id] = c;
  ArmEvents();
}

void HttpServer::Impl::ArmEvents() {
  if (events_armed_ || stopping_ || subscribers_.empty()) return;
  events_armed_ = true;
  events_timer_.expires_after(kEventPeriod);
  events_timer_.async_wait([self = shared_from_this()](boost::system::error_code ec) {
    self->events_armed_ = false;
    if (!ec) self->Tick();
  });
}

// One snapshot of the active jobs (memory, not the store) per period for all
// subscribers; the timer runs only while somebody listens.
void HttpServer::Impl::Tick() {
  if (stopping_ || subscribers_.empty()) return;
  const std::string event = "event: jobs\ndata: " + dashboard_->ActiveJobsJson() + "\n\n";
  std::vector<std::shared_ptr<Connection>> slow;
  for (const auto& [id, c] : subscribers_) {
    if (!c->SendEvent(event)) slow.push_back(c);
  }
  for (auto& c : slow) c->Close();  // its pending wait ends in Finish(), which unsubscribes it
  ArmEvents();
}

void HttpServer::Impl::Shutdown() {
  if (stopping_) return;
  stopping_ = true;
  boost::system::error_code ec;
  acceptor_.close(ec);
  events_timer_.cancel();
  for (auto& [id, weak] : connections_) {
    if (auto c = weak.lock()) c->Close();
  }
  subscribers_.clear();
  if (dashboard_) dashboard_->Stop();
}

HttpServer::HttpServer(Service& service, const HttpOptions& options)
    : impl_(std::make_shared<Impl>(service, options)) {}
HttpServer::~HttpServer() = default;
Status HttpServer::Start() { return impl_->Start(); }
std::uint16_t HttpServer::port() const { return impl_->port(); }

}  // namespace servobench::server
