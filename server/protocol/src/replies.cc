// The server's replies and events as JSON objects, and their serialisation
// (protocol.h).
#include "servobench/server/protocol/protocol.h"

namespace servobench::server::protocol {

using nlohmann::json;

// ---------------------------------------------------------------- replies

json HelloReply(const json& id, std::string_view server_version) {
  return {{"type", "hello"}, {"id", id}, {"version", kProtocolVersion}, {"server", std::string(server_version)}};
}

json Accepted(const json& id, std::string_view job_id) {
  return {{"type", "accepted"}, {"id", id}, {"job_id", std::string(job_id)}};
}

json Progress(const json& id, std::string_view job_id, std::int64_t done, std::int64_t total, std::string_view unit) {
  return {{"type", "progress"}, {"id", id},       {"job_id", std::string(job_id)},
          {"done", done},       {"total", total}, {"unit", std::string(unit)}};
}

json ResultReply(const json& id, std::string_view job_id, std::string_view state, const json& metrics,
                 std::string_view error) {
  json j = {{"type", "result"},
            {"id", id},
            {"job_id", std::string(job_id)},
            {"state", std::string(state)},
            {"metrics", metrics}};
  if (!error.empty()) j["error"] = std::string(error);
  return j;
}

json StatusReply(const json& id, const json& jobs) { return {{"type", "status"}, {"id", id}, {"jobs", jobs}}; }

json ListReply(const json& id, const json& jobs) { return {{"type", "list"}, {"id", id}, {"jobs", jobs}}; }

json CancelledReply(const json& id, std::string_view job_id) {
  return {{"type", "cancelled"}, {"id", id}, {"job_id", std::string(job_id)}};
}

json AttachedReply(const json& id, std::string_view job_id) {
  return {{"type", "attached"}, {"id", id}, {"job_id", std::string(job_id)}};
}

json Error(const json& id, ErrorCode code, std::string_view message) {
  return {{"type", "error"}, {"id", id}, {"code", std::string(ToString(code))}, {"message", std::string(message)}};
}

json Error(const RequestError& error) { return Error(error.id, error.code, error.message); }

std::string Serialize(const json& message) {
  std::string line = message.dump(-1, ' ', false, json::error_handler_t::replace);
  line += '\n';
  return line;
}

}  // namespace servobench::server::protocol
