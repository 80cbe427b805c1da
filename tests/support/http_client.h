// A blocking HTTP/1.1 client for the dashboard's loopback tests (Boost.Beast):
// one request per connection to 127.0.0.1:PORT, the response's status,
// headers and body. RawHttp sends bytes as they are (malformed requests,
// oversize headers, a stalled half request) and returns what came back
// until the server closed the connection or the timeout passed.
#pragma once

#include <poll.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <string>

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp uses std::exchange without it

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

namespace servobench::testing {

struct HttpReply {
  unsigned status = 0;
  std::map<std::string, std::string> headers;  // field names as sent (case kept)
  std::string body;
  std::string Header(const std::string& name) const {
    const auto it = headers.find(name);
    return it == headers.end() ? std::string() : it->second;
  }
};

inline HttpReply Http(std::uint16_t port, const std::string& method, const std::string& target,
                      const std::string& body = "", const std::map<std::string, std::string>& headers = {}) {
  namespace beast = boost::beast;
  namespace bhttp = beast::http;
  boost::asio::io_context io;
  beast::tcp_stream stream(io);
  stream.connect(boost::asio::ip::tcp::endpoint(boost::asio::ip::make_address("127.0.0.1"), port));
  bhttp::request<bhttp::string_body> req(bhttp::string_to_verb(method), target, 11);
  req.set(bhttp::field::host, "127.0.0.1:" + std::to_string(port));
  if (!body.empty() || method == "POST") req.set(bhttp::field::content_type, "application/json");
  for (const auto& [k, v] : headers) req.set(k, v);
  req.body() = body;
  req.prepare_payload();
  stream.expires_after(std::chrono::seconds(120));
  // A server may answer before it has read the whole request (413 for an
  // oversize body) and close: the rest of the write then fails (EPIPE,
  // ECONNRESET), but the answer is already here. As a browser or curl does,
  // read it; only when there is none is the write's error the result.
  beast::error_code write_error;
  bhttp::write(stream, req, write_error);
  beast::flat_buffer buffer;
  bhttp::response_parser<bhttp::string_body> parser;
  parser.body_limit(1u << 30);
  beast::error_code read_error;
  bhttp::read(stream, buffer, parser, read_error);
  if (read_error) throw beast::system_error(write_error ? write_error : read_error);
  const auto& res = parser.get();
  HttpReply out;
  out.status = res.result_int();
  for (const auto& f : res) out.headers[std::string(f.name_string())] = std::string(f.value());
  out.body = res.body();
  beast::error_code ec;
  stream.socket().shutdown(boost::asio::ip::tcp::socket::shutdown_both, ec);
  return out;
}

// Sends `bytes`, then reads until the server closes or timeout_s passes
// (*closed tells which); returns what was read.
inline std::string RawHttp(std::uint16_t port, const std::string& bytes, double timeout_s, bool* closed = nullptr) {
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket socket(io);
  socket.connect(boost::asio::ip::tcp::endpoint(boost::asio::ip::make_address("127.0.0.1"), port));
  boost::system::error_code ec;
  boost::asio::write(socket, boost::asio::buffer(bytes), ec);
  std::string out;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  bool eof = false;
  while (!eof && std::chrono::steady_clock::now() < deadline) {
    pollfd pfd{socket.native_handle(), POLLIN, 0};
    if (::poll(&pfd, 1, 50) <= 0) continue;
    char data[65536];
    const std::size_t n = socket.read_some(boost::asio::buffer(data), ec);
    if (ec) {
      eof = true;
    } else {
      out.append(data, n);
    }
  }
  if (closed != nullptr) *closed = eof;
  return out;
}

}  // namespace servobench::testing
