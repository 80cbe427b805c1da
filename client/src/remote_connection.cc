#include "servobench/client/remote.h"

#include <poll.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <boost/asio.hpp>
#include <nlohmann/json.hpp>

#include "remote_internal.h"
#include "servobench/server/protocol/protocol.h"

namespace servobench::client {
namespace {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using nlohmann::json;
namespace proto = servobench::server::protocol;

}  // namespace

Result<ServerAddress> ParseServerAddress(const std::string& text) {
  const auto colon = text.rfind(':');
  ServerAddress address;
  address.host = colon == std::string::npos ? text : text.substr(0, colon);
  if (address.host.empty()) return Error("--server " + text + ": expected HOST:PORT");
  if (colon != std::string::npos) {
    const std::string p = text.substr(colon + 1);
    char* end = nullptr;
    const long v = std::strtol(p.c_str(), &end, 10);
    if (p.empty() || *end != '\0' || v < 1 || v > 65535) {
      return Error("--server " + text + ": port must be in [1, 65535], got '" + p + "'");
    }
    address.port = static_cast<std::uint16_t>(v);
  }
  return address;
}

struct RemoteConnection::Impl {
  asio::io_context io;
  tcp::socket socket{io};
  proto::LineFramer framer;
  std::int64_t next_id = 1;
};

RemoteConnection::RemoteConnection() : impl_(std::make_unique<Impl>()) {}
RemoteConnection::~RemoteConnection() = default;

Result<std::unique_ptr<RemoteConnection>> RemoteConnection::Open(const ServerAddress& address,
                                                                 const std::string& token) {
  std::unique_ptr<RemoteConnection> c(new RemoteConnection());
  boost::system::error_code ec;
  tcp::resolver resolver(c->impl_->io);
  const auto endpoints = resolver.resolve(address.host, std::to_string(address.port), ec);
  if (!ec) asio::connect(c->impl_->socket, endpoints, ec);
  if (ec) return Error("cannot connect: " + ec.message());
  boost::system::error_code nodelay_ec;  // lockstep commands are small lines: no Nagle delay
  c->impl_->socket.set_option(tcp::no_delay(true), nodelay_ec);
  json hello = {{"type", "hello"}, {"id", "hello"}, {"version", proto::kProtocolVersion}, {"client", "servobench-cli"}};
  if (!token.empty()) hello["token"] = token;
  const Result<json> reply = c->Call(hello, 30.0);
  if (!reply) return reply.error();
  if (reply->value("type", "") == "error") {
    return Error(reply->value("message", std::string("hello refused")) + " (" + reply->value("code", std::string("?")) +
                 ")");
  }
  return c;
}

Status RemoteConnection::Send(const json& request) {
  boost::system::error_code ec;
  asio::write(impl_->socket, asio::buffer(proto::Serialize(request)), ec);
  if (ec) return Error("send failed: " + ec.message());
  return {};
}

Status RemoteConnection::SendLine(std::string_view line) {
  boost::system::error_code ec;
  asio::write(impl_->socket, asio::buffer(line.data(), line.size()), ec);
  if (ec) return Error("send failed: " + ec.message());
  return {};
}

Result<json> RemoteConnection::Read(double timeout_s, const std::function<bool()>& interrupt) {
  std::string line;
  if (Status read = ReadLine(line, timeout_s, interrupt); !read) return read.error();
  return ParseLine(line);
}

Result<json> RemoteConnection::ParseLine(std::string_view line) {
  auto parsed = proto::ParseReply(line);
  if (auto* e = std::get_if<proto::RequestError>(&parsed)) {
    return Error("unreadable reply from the server: " + e->message);
  }
  return std::get<json>(std::move(parsed));
}

Status RemoteConnection::ReadLine(std::string& line, double timeout_s, const std::function<bool()>& interrupt) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    const auto next = impl_->framer.Pop(&line);
    if (next == proto::LineFramer::Next::kTooLong) return Error("the server sent a line above the size limit");
    if (next == proto::LineFramer::Next::kLine) {
      if (line.empty()) continue;
      return {};
    }
    if (interrupt && interrupt()) return Error("interrupted", ReadError::kInterrupted);
    if (std::chrono::steady_clock::now() > deadline) {
      return Error("no reply from the server within " + std::to_string(static_cast<int>(timeout_s)) + " s");
    }
    pollfd pfd{impl_->socket.native_handle(), POLLIN, 0};
    const int ready = ::poll(&pfd, 1, 100);
    if (ready <= 0) continue;  // timeout or EINTR (Ctrl-C): check interrupt/deadline again
    char buffer[65536];
    boost::system::error_code ec;
    const std::size_t n = impl_->socket.read_some(asio::buffer(buffer), ec);
    if (ec) return Error(ec == asio::error::eof ? "the server closed the connection" : "read failed: " + ec.message());
    impl_->framer.Append(std::string_view(buffer, n));
  }
}

Result<json> RemoteConnection::Call(const json& request, double timeout_s) {
  if (Status sent = Send(request); !sent) return sent.error();
  for (;;) {
    Result<json> reply = Read(timeout_s);
    if (!reply) return reply;
    if (!reply->contains("id") || (*reply)["id"] == request["id"] || (*reply)["id"].is_null()) return reply;
  }
}

namespace internal {

std::unique_ptr<RemoteConnection> Connect(const std::string& server, const std::string& token) {
  const Result<ServerAddress> address = ParseServerAddress(server);
  if (!address) {
    std::fprintf(stderr, "error: %s\n", address.error().message.c_str());
    return nullptr;
  }
  Result<std::unique_ptr<RemoteConnection>> c = RemoteConnection::Open(*address, token);
  if (!c) {
    std::fprintf(stderr, "error: --server %s: %s\n", server.c_str(), c.error().message.c_str());
    return nullptr;
  }
  return std::move(c).value();
}

int PrintError(const json& reply) {
  std::fprintf(stderr, "error: %s (%s)\n", reply.value("message", std::string("?")).c_str(),
               reply.value("code", std::string("?")).c_str());
  return 2;
}

Answer Ask(RemoteConnection& c, const json& request) {
  Result<json> reply = c.Call(request);
  if (!reply) {
    std::fprintf(stderr, "error: %s\n", reply.error().message.c_str());
    return {std::nullopt, 3};
  }
  if (reply->value("type", "") == "error") return {std::nullopt, PrintError(*reply)};
  return {std::move(reply).value(), 0};
}

}  // namespace internal
}  // namespace servobench::client
