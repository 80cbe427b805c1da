// One protocol connection of the service (service_impl.h): reads lines,
// hands requests to the service, writes replies in order.
#pragma once

#include "service_impl.h"

namespace servobench::server {

// One connection: reads lines, hands requests to the service, writes replies
// in order. Lives on the I/O thread only.
class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(Service::Impl& service, tcp::socket socket, std::uint64_t id)
      : service_(service),
        socket_(std::move(socket)),
        timer_(socket_.get_executor()),
        framer_(service.options().max_line_bytes),
        id_(id),
        last_request_(Clock::now()) {
    boost::system::error_code ec;
    const auto peer = socket_.remote_endpoint(ec);
    peer_ = ec ? std::string("unknown") : peer.address().to_string() + ":" + std::to_string(peer.port());
  }

  void Start() {
    Read();
    ArmTimer();
  }
  std::uint64_t id() const { return id_; }
  const std::string& peer() const { return peer_; }
  bool authorized() const { return authorized_ || service_.options().token.empty(); }
  void set_authorized() { authorized_ = true; }
  std::set<std::string>& jobs() { return jobs_; }
  std::set<std::string>& controlled() { return controlled_; }  // jobs this connection is the controller of
  int& pending_submits() { return pending_submits_; }  // submits being checked or stored, not yet queued
  bool closed() const { return closed_; }

  void Send(const json& message) {
    if (closed_) return;
    std::string line = proto::Serialize(message);
    pending_bytes_ += line.size();
    if (pending_bytes_ > service_.options().max_output_bytes) {
      // The client reads nothing back: do not buffer without bound. No
      // error reply: it would only queue behind what was not read.
      Close();
      return;
    }
    out_.push_back(std::move(line));
    if (!writing_) Write();
  }

  // A line built elsewhere (the lockstep events), with its '\n'.
  void SendLine(std::string line) {
    if (closed_) return;
    pending_bytes_ += line.size();
    if (pending_bytes_ > service_.options().max_output_bytes) {
      Close();
      return;
    }
    out_.push_back(std::move(line));
    if (!writing_) Write();
  }

  // Sends the last message, then closes (errors that end the connection).
  void SendAndClose(const json& message) {
    Send(message);
    close_after_write_ = true;
    if (!writing_) Close();
  }

  void Close() {
    if (closed_) return;
    closed_ = true;
    timer_.cancel();
    boost::system::error_code ec;
    socket_.shutdown(tcp::socket::shutdown_both, ec);
    socket_.close(ec);
    if (!writing_) {
      out_.clear();  // a write in flight still uses out_.front(); its handler clears
      pending_bytes_ = 0;
    }
    service_.OnDisconnect(id_);
  }

 private:
  using Clock = std::chrono::steady_clock;

  // One timer per connection, set to the earliest of: the line deadline
  // (first byte of an unfinished line + line_timeout_s) and the idle
  // deadline (last request + idle_timeout_s). When it fires, the deadline
  // that passed closes the connection with a `timeout` error; an idle
  // deadline reached while a job of this connection is queued or running
  // only moves on (waiting for a result is not idleness).
  void ArmTimer() {
    if (closed_ || close_after_write_) return;
    const ServiceOptions& o = service_.options();
    std::optional<Clock::time_point> deadline;
    if (line_started_ && o.line_timeout_s > 0) deadline = *line_started_ + ToDuration(o.line_timeout_s);
    if (o.idle_timeout_s > 0) {
      const auto idle = last_request_ + ToDuration(o.idle_timeout_s);
      if (!deadline || idle < *deadline) deadline = idle;
    }
    if (!deadline) return;
    timer_.expires_at(*deadline);  // cancels a pending wait (its handler sees operation_aborted)
    timer_.async_wait([this, self = shared_from_this()](boost::system::error_code ec) {
      if (ec || closed_ || close_after_write_) return;
      OnTimer();
    });
  }

  void OnTimer() {
    const ServiceOptions& o = service_.options();
    const auto now = Clock::now();
    if (line_started_ && o.line_timeout_s > 0 && now >= *line_started_ + ToDuration(o.line_timeout_s)) {
      SendAndClose(proto::Error(nullptr, proto::ErrorCode::kTimeout,
                                "a line was started " + FormatSeconds(o.line_timeout_s) +
                                    " s ago and not finished (--line-timeout-s); closing the connection"));
      return;
    }
    if (o.idle_timeout_s > 0 && now >= last_request_ + ToDuration(o.idle_timeout_s)) {
      if (pending_submits_ > 0 || service_.HasActiveJobs(jobs_) || service_.HasActiveJobs(controlled_)) {
        last_request_ = now;
      } else {
        SendAndClose(proto::Error(nullptr, proto::ErrorCode::kTimeout,
                                  "no request for " + FormatSeconds(o.idle_timeout_s) +
                                      " s and no job queued or running (--idle-timeout-s); closing the connection"));
        return;
      }
    }
    ArmTimer();
  }

  static Clock::duration ToDuration(double seconds) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  }
  static std::string FormatSeconds(double seconds) {
    std::ostringstream os;
    os << seconds;
    return os.str();
  }

  void Read() {
    auto self = shared_from_this();
    socket_.async_read_some(asio::buffer(buffer_), [this, self](boost::system::error_code ec, std::size_t n) {
      if (ec) {
        Close();
        return;
      }
      framer_.Append(std::string_view(buffer_.data(), n));
      std::string line;
      bool popped = false;
      for (;;) {
        if (closed_ || close_after_write_) return;
        const auto next = framer_.Pop(&line);
        if (next == proto::LineFramer::Next::kNeedMore) break;
        popped = true;
        if (next == proto::LineFramer::Next::kTooLong) {
          SendAndClose(proto::Error(nullptr, proto::ErrorCode::kLineTooLong,
                                    "line longer than " + std::to_string(service_.options().max_line_bytes) +
                                        " bytes; closing the connection"));
          return;
        }
        if (line.empty()) continue;
        // Lockstep commands in the layout the C++ client writes skip the JSON tree.
        if (authorized() && line.starts_with("{\"type\":\"command\",")) {
          proto::Request command;
          if (lockstep::ReadCommandLine(line, command)) {
            service_.OnRequest(self, std::move(command));
            continue;
          }
        }
        auto parsed = proto::ParseRequest(line);
        if (auto* err = std::get_if<proto::RequestError>(&parsed)) {
          if (!authorized()) {
            SendAndClose(proto::Error(err->id, proto::ErrorCode::kUnauthorized, "the first request must be hello with the token"));
            return;
          }
          Send(proto::Error(err->id, err->code, err->message));
          if (err->type == "command") service_.OnBadCommand(self, *err);
          continue;
        }
        service_.OnRequest(self, std::move(std::get<proto::Request>(parsed)));
      }
      if (closed_ || close_after_write_) return;
      // The line clock runs from the first byte of the line still unfinished.
      const auto now = Clock::now();
      if (popped) last_request_ = now;
      if (framer_.buffered() == 0) {
        line_started_.reset();
      } else if (popped || !line_started_) {
        line_started_ = now;
      }
      ArmTimer();
      Read();
    });
  }

  void Write() {
    writing_ = true;
    auto self = shared_from_this();
    asio::async_write(socket_, asio::buffer(out_.front()), [this, self](boost::system::error_code ec, std::size_t) {
      pending_bytes_ -= out_.front().size();
      out_.pop_front();
      writing_ = false;
      if (ec || closed_) {
        out_.clear();
        pending_bytes_ = 0;
        Close();
        return;
      }
      if (!out_.empty()) {
        Write();
      } else if (close_after_write_) {
        Close();
      }
    });
  }

  Service::Impl& service_;
  tcp::socket socket_;
  asio::steady_timer timer_;
  proto::LineFramer framer_;
  std::uint64_t id_;
  Clock::time_point last_request_;                 // last complete line (or the connection)
  std::optional<Clock::time_point> line_started_;  // first byte of the unfinished line
  std::string peer_;
  std::array<char, 64 * 1024> buffer_{};
  std::deque<std::string> out_;
  std::size_t pending_bytes_ = 0;
  bool writing_ = false;
  bool closed_ = false;
  bool close_after_write_ = false;
  bool authorized_ = false;
  int pending_submits_ = 0;
  std::set<std::string> jobs_;
  std::set<std::string> controlled_;
};

}  // namespace servobench::server
