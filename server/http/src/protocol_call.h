// A write of the dashboard (submit, cancel) made through the line protocol
// (server/PROTOCOL.md): a fresh loopback connection to the own server,
// `hello` with the server's token, then the request with id 2. The reply to
// it (an `error` reply included) is handed to `done` on the I/O thread; a
// connection that fails or no reply within timeout_s gives an `error` reply
// of code `internal` naming what failed. Asynchronous: the I/O thread that
// serves this connection is the one that runs the call.
#pragma once

#include <functional>
#include <string>

#include <utility>  // before Asio (Boost 1.74's awaitable.hpp)

#include <boost/asio.hpp>
#include <nlohmann/json.hpp>

namespace servobench::server::http {

void ProtocolCall(boost::asio::io_context& io, const boost::asio::ip::tcp::endpoint& server, const std::string& token,
                  nlohmann::json request, double timeout_s, std::function<void(nlohmann::json)> done);

}  // namespace servobench::server::http
