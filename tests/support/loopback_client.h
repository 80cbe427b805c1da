// A raw line-protocol client for the loopback tests of the service
// (server/PROTOCOL.md): a plain Asio socket to 127.0.0.1:PORT that sends
// bytes or JSON lines and reads lines (or parsed JSON) with timeouts. Raw on
// purpose: a test can send exactly the bytes it means (half lines, floods,
// invalid UTF-8), read nothing, and see when the server closes the
// connection. Needs Boost::system linked.
#pragma once

#include <poll.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp uses std::exchange without it

#include <boost/asio.hpp>
#include <boost/system/system_error.hpp>
#include <nlohmann/json.hpp>

namespace servobench::testing {

class Client {
 public:
  // Connects to 127.0.0.1:port. receive_buffer_bytes > 0 shrinks the
  // kernel's receive buffer before connecting (a client that reads nothing
  // then holds little in the kernel, and the server's own buffer is what
  // fills). A failed connect throws boost::system::system_error, unless
  // connect_error is given: then the error is stored there (cleared on
  // success) and the client must not be used.
  explicit Client(std::uint16_t port, int receive_buffer_bytes = 0,
                  boost::system::error_code* connect_error = nullptr)
      : socket_(io_) {
    const boost::asio::ip::tcp::endpoint endpoint(boost::asio::ip::make_address("127.0.0.1"), port);
    boost::system::error_code ec;
    socket_.open(endpoint.protocol(), ec);
    if (!ec && receive_buffer_bytes > 0) {
      socket_.set_option(boost::asio::socket_base::receive_buffer_size(receive_buffer_bytes), ec);
    }
    if (!ec) socket_.connect(endpoint, ec);
    if (connect_error != nullptr) {
      *connect_error = ec;
    } else if (ec) {
      throw boost::system::system_error(ec);
    }
  }

  // Writes `bytes` as they are; false once the server has closed the connection.
  bool SendRaw(const std::string& bytes) {
    boost::system::error_code ec;
    boost::asio::write(socket_, boost::asio::buffer(bytes), ec);
    return !ec;
  }
  // One request line: j.dump() and '\n'. (A std::string would convert to a
  // JSON string here: send raw text with SendRaw.)
  bool Send(const nlohmann::json& j) { return SendRaw(j.dump() + "\n"); }

  // The next line (without its '\n'); nullopt on EOF or after timeout_s.
  // On EOF *closed (if given) is set to true.
  std::optional<std::string> ReadLine(double timeout_s = 60.0, bool* closed = nullptr) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
    for (;;) {
      const auto nl = buffer_.find('\n');
      if (nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        return line;
      }
      if (eof_) {
        if (closed != nullptr) *closed = true;
        return std::nullopt;
      }
      if (Clock::now() > deadline) return std::nullopt;
      Fill(50);
    }
  }
  // The next line, parsed (a line that is not JSON throws); nullopt as ReadLine.
  std::optional<nlohmann::json> Read(double timeout_s = 60.0) {
    auto line = ReadLine(timeout_s);
    if (!line) return std::nullopt;
    return nlohmann::json::parse(*line);
  }
  // Reads until a message of `type`, skipping everything else (error replies
  // too) and counting the `progress` events on the way in *progress_events.
  // timeout_s bounds the wait for each message.
  std::optional<nlohmann::json> ReadUntil(const std::string& type, int* progress_events = nullptr,
                                          double timeout_s = 120.0) {
    for (;;) {
      auto m = Read(timeout_s);
      if (!m) return std::nullopt;
      if ((*m)["type"] == type) return m;
      if (progress_events != nullptr && (*m)["type"] == "progress") ++*progress_events;
    }
  }
  // The next message of `type`, or an error reply, whichever comes first.
  std::optional<nlohmann::json> ReadUntilOrError(const std::string& type, double timeout_s = 300.0) {
    for (;;) {
      auto m = Read(timeout_s);
      if (!m || (*m)["type"] == type || (*m)["type"] == "error") return m;
    }
  }

  // Reads (and drops) everything until EOF (true) or the timeout (false);
  // the bytes read are counted in received_bytes().
  bool DrainUntilClosed(double timeout_s) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (!eof_ && Clock::now() < deadline) {
      Fill(50);
      buffer_.clear();
    }
    return eof_;
  }
  // Whether the server closes the connection within timeout_s (drains until then).
  bool Closed(double timeout_s = 10.0) { return DrainUntilClosed(timeout_s); }
  // Every byte received so far.
  std::size_t received_bytes() const { return received_; }

  // Closes our end (a client that leaves).
  void Close() {
    boost::system::error_code ec;
    socket_.close(ec);
  }

 private:
  using Clock = std::chrono::steady_clock;

  // Waits up to poll_ms for data and appends what arrives; a read error
  // (EOF, reset) marks the connection closed.
  void Fill(int poll_ms) {
    pollfd pfd{socket_.native_handle(), POLLIN, 0};
    if (::poll(&pfd, 1, poll_ms) <= 0) return;
    char data[65536];
    boost::system::error_code ec;
    const std::size_t n = socket_.read_some(boost::asio::buffer(data), ec);
    if (ec) {
      eof_ = true;
      return;
    }
    received_ += n;
    buffer_.append(data, n);
  }

  boost::asio::io_context io_;
  boost::asio::ip::tcp::socket socket_;
  std::string buffer_;
  std::size_t received_ = 0;
  bool eof_ = false;
};

}  // namespace servobench::testing
