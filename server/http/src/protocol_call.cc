#include "protocol_call.h"

#include <chrono>
#include <memory>

#include "servobench/server/protocol/protocol.h"

namespace servobench::server::http {
namespace {

namespace asio = boost::asio;
using json = nlohmann::json;
namespace proto = protocol;

struct Call : std::enable_shared_from_this<Call> {
  Call(asio::io_context& io, std::function<void(json)> d) : socket(io), timer(io), done(std::move(d)) {}

  void Finish(json reply) {
    if (!done) return;
    auto callback = std::move(done);
    done = nullptr;
    boost::system::error_code ec;
    timer.cancel();
    socket.close(ec);
    callback(std::move(reply));
  }
  void Fail(const std::string& what) {
    Finish(proto::Error(2, proto::ErrorCode::kInternal, "dashboard: the loopback protocol call failed: " + what));
  }
  void ReadLine() {
    asio::async_read_until(socket, buffer, '\n', [self = shared_from_this()](boost::system::error_code ec, std::size_t n) {
      if (ec) return self->Fail(ec.message());
      std::string line(asio::buffers_begin(self->buffer.data()), asio::buffers_begin(self->buffer.data()) + n);
      self->buffer.consume(n);
      json reply = json::parse(line, nullptr, false);
      if (reply.is_discarded() || !reply.is_object()) return self->Fail("a reply that is not JSON");
      const bool ours = reply.value("id", json()) == 2 && reply.value("type", "") != "progress";
      if (ours || (reply.value("type", "") == "error" && reply.value("id", json()) != 2)) return self->Finish(std::move(reply));
      self->ReadLine();
    });
  }

  asio::ip::tcp::socket socket;
  asio::steady_timer timer;
  asio::streambuf buffer;
  std::string out;
  std::function<void(json)> done;
};

}  // namespace

void ProtocolCall(asio::io_context& io, const asio::ip::tcp::endpoint& server, const std::string& token, json request,
                  double timeout_s, std::function<void(json)> done) {
  auto call = std::make_shared<Call>(io, std::move(done));
  json hello = {{"type", "hello"}, {"id", 1}, {"version", 1}, {"client", "servobench dashboard"}};
  if (!token.empty()) hello["token"] = token;
  request["id"] = 2;
  call->out = proto::Serialize(hello) + proto::Serialize(request);
  call->timer.expires_after(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(timeout_s)));
  call->timer.async_wait([weak = std::weak_ptr<Call>(call)](boost::system::error_code ec) {
    if (auto c = weak.lock(); c && !ec) c->Fail("no reply in time");
  });
  call->socket.async_connect(server, [call](boost::system::error_code ec) {
    if (ec) return call->Fail("connect: " + ec.message());
    asio::async_write(call->socket, asio::buffer(call->out), [call](boost::system::error_code wec, std::size_t) {
      if (wec) return call->Fail("write: " + wec.message());
      call->ReadLine();
    });
  });
}

}  // namespace servobench::server::http
