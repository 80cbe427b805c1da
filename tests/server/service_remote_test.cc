// Remote controllers over loopback (server/PROTOCOL.md, "Remote
// controllers"): raw socket clients that play the controller connection
// line by line, well (hover commands) and badly (silence, leaving, malformed
// commands), against a Service on a free port.
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/server/service/service.h"
#include "files.h"
#include "loopback_client.h"
#include "mission_yaml.h"
#include "running_service.h"
#include "test_paths.h"

namespace servobench::server {
namespace {

using nlohmann::json;
using servobench::testing::Client;
using servobench::testing::FreshDir;
using servobench::testing::ReadText;
using servobench::testing::RunningService;

constexpr double kHoverThrustN = 1.5 * 9.81;  // paper_sim's vehicle

// paper_sim with every segment `segment_s` long and its vehicle remote at the wrench level.
std::string RemotePaperSim(double segment_s, const std::string& extra = "") {
  std::string yaml = servobench::testing::PaperSimWithSegments(segment_s);
  const std::string local = "\n      type: ibvs_mpc\n";
  yaml.replace(yaml.find(local), local.size(), "\n      type: remote\n      command: wrench\n");
  return yaml + extra;
}
// The same vehicle with its in-process controller (no remote vehicle).
std::string LocalPaperSim(double segment_s) {
  std::string yaml = RemotePaperSim(segment_s);
  const std::string remote = "type: remote\n      command: wrench";
  yaml.replace(yaml.find(remote), remote.size(), "type: ibvs_mpc");
  return yaml;
}

ServiceOptions Options(const std::filesystem::path& dir, int timeout_ms = 10000) {
  ServiceOptions o;
  o.port = 0;
  o.workers = 1;
  o.data_dir = dir;
  o.controller_timeout_ms = timeout_ms;
  return o;
}

json Submit(const std::string& yaml, const std::string& id, const std::string& controller = "submitter",
            const std::string& kind = "run") {
  return {{"type", "submit"}, {"id", id}, {"kind", kind}, {"scenario", yaml}, {"options", {{"controller", controller}}}};
}

json Hover(const std::string& job_id, const json& observe) {
  json commands = json::array();
  for (std::size_t i = 0; i < observe["vehicles"].size(); ++i) commands.push_back({0.0, 0.0, 0.0, kHoverThrustN});
  return {{"type", "command"},   {"id", observe["tick"]},   {"job_id", job_id},
          {"trial", observe["trial"]}, {"tick", observe["tick"]}, {"commands", commands}};
}

// Reads until a message of one of the types (skipping progress events).
json Next(Client& c, std::initializer_list<const char*> types) {
  for (;;) {
    auto m = c.Read(60.0);
    if (!m) {
      ADD_FAILURE() << "no message";
      return json();
    }
    for (const char* t : types) {
      if ((*m)["type"] == t) return *m;
    }
    if ((*m)["type"] != "progress") {
      ADD_FAILURE() << "unexpected " << m->dump();
      return *m;
    }
  }
}

// Answers every observe with hover until the result; counts the observes.
json FlyHover(Client& c, const std::string& job_id, int* observes = nullptr, int* starts = nullptr) {
  for (;;) {
    const json m = Next(c, {"observe", "controller_start", "result"});
    if (m["type"] == "result" || m.is_null()) return m;
    if (m["type"] == "controller_start") {
      if (starts != nullptr) ++*starts;
      continue;
    }
    if (observes != nullptr) ++*observes;
    c.Send(Hover(job_id, m));
  }
}

// The stored result once the job has ended (polled from a new connection).
json StoredResult(std::uint16_t port, const std::string& job_id) {
  Client c(port);
  for (int i = 0; i < 600; ++i) {
    c.Send({{"type", "result"}, {"id", i}, {"job_id", job_id}});
    const json r = Next(c, {"result", "error"});
    if (r["state"] != "queued" && r["state"] != "running") return r;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ADD_FAILURE() << "job " << job_id << " did not end";
  return json();
}

TEST(RemoteLockstep, ControllerStartThenOneObservePerTickUntilTheResult) {
  const auto dir = FreshDir("remote_lockstep");
  RunningService server(Options(dir));
  Client c(server.port());
  c.Send(Submit(RemotePaperSim(0.05), "s1"));
  const json accepted = Next(c, {"accepted"});
  const std::string job_id = accepted["job_id"];
  const json start = Next(c, {"controller_start"});
  EXPECT_EQ(start["id"], "s1");
  EXPECT_EQ(start["job_id"], job_id);
  EXPECT_EQ(start["trial"], 0);
  EXPECT_FALSE(start.contains("variant"));
  ASSERT_EQ(start["vehicles"].size(), 1u);
  const json& v = start["vehicles"][0];
  EXPECT_EQ(v["index"], 0);
  EXPECT_EQ(v["name"], "uav0");
  EXPECT_EQ(v["command"], "wrench");
  const json& setup = v["setup"];
  EXPECT_EQ(setup["mass_kg"], 1.5);
  EXPECT_EQ(setup["inertia_kgm2"], json({0.034, 0.046, 0.098}));
  EXPECT_EQ(setup["gravity_mps2"], 9.81);
  EXPECT_EQ(setup["R_BC"], json({{0.0, 0.0, 1.0}, {-1.0, 0.0, 0.0}, {0.0, -1.0, 0.0}}));
  EXPECT_EQ(setup["p_BC_m"], json({0.0, 0.0, 0.0}));
  EXPECT_EQ(setup["intrinsics"], json({{"fx_px", 700.0}, {"fy_px", 700.0}, {"cx_px", 640.0}, {"cy_px", 360.0},
                                       {"width_px", 1280}, {"height_px", 720}}));
  EXPECT_EQ(setup["control_period_s"], 0.01);
  EXPECT_EQ(setup["num_points"], 4);
  EXPECT_EQ(setup["goal"].size(), 4u);
  EXPECT_NEAR(setup["goal_yaw_rad"].get<double>(), 0.0, 1e-12);
  // 4 segments of 5 ticks: ticks 0..19, one observe each, then the result.
  for (int k = 0; k < 20; ++k) {
    const json o = Next(c, {"observe"});
    ASSERT_EQ(o["tick"], k);
    EXPECT_EQ(o["trial"], 0);
    EXPECT_EQ(o["id"], "s1");
    EXPECT_EQ(o["time_s"].get<double>(), static_cast<double>(k) * 0.01);
    ASSERT_EQ(o["vehicles"].size(), 1u);
    const json& ov = o["vehicles"][0];
    EXPECT_EQ(ov["index"], 0);
    EXPECT_EQ(ov["features"].size(), 4u);
    EXPECT_EQ(ov["desired"].size(), 4u);
    EXPECT_EQ(ov["segment"], k / 5);
    EXPECT_EQ(ov["goal_changed"], k % 5 == 0);
    EXPECT_EQ(ov["q_WB"].size(), 4u);
    // The last command is what was applied (the hover wrench is within every limit).
    EXPECT_EQ(ov["last_command"], k == 0 ? json({0.0, 0.0, 0.0, 0.0}) : json({0.0, 0.0, 0.0, kHoverThrustN}));
    c.Send(Hover(job_id, o));
  }
  const json result = Next(c, {"result"});
  EXPECT_EQ(result["id"], "s1");
  EXPECT_EQ(result["state"], "finished");
  const json& vehicle = result["metrics"]["vehicles"][0];
  EXPECT_EQ(vehicle["controller"], "remote");
  EXPECT_EQ(vehicle["solver"]["count"], 0);
  EXPECT_FALSE(vehicle["status"].get<std::string>().starts_with("controller_")) << vehicle.dump();
  EXPECT_EQ(result["metrics"]["sim_time_s"], 0.2);
}

TEST(RemoteLockstep, ASilentControllerTimesOutAndTheResultIsStored) {
  const auto dir = FreshDir("remote_timeout");
  RunningService server(Options(dir, 200));
  Client c(server.port());
  c.Send(Submit(RemotePaperSim(0.05), "s"));
  const std::string job_id = Next(c, {"accepted"})["job_id"];
  Next(c, {"controller_start"});
  EXPECT_EQ(Next(c, {"observe"})["tick"], 0);  // never answered
  const json result = Next(c, {"result"});
  EXPECT_EQ(result["state"], "finished");
  const json& vehicle = result["metrics"]["vehicles"][0];
  EXPECT_EQ(vehicle["status"], "controller_timeout");
  EXPECT_EQ(vehicle["reason"],
            "controller_timeout at t = 0.00 s: no command within 200 ms (--controller-timeout-ms) (tick 0)");
  EXPECT_EQ(vehicle["segments"][0]["status"], "controller_timeout");
  EXPECT_EQ(StoredResult(server.port(), job_id)["metrics"], result["metrics"]);
  // The connection keeps serving.
  c.Send({{"type", "list"}, {"id", "l"}});
  EXPECT_EQ(Next(c, {"list"})["id"], "l");
}

TEST(RemoteLockstep, AControllerThatLeavesEndsItsJobAsControllerDisconnected) {
  // The submitter drives its own job and leaves after 3 ticks: the job is
  // not cancelled (as other jobs of a leaving client are) but ends with
  // controller_disconnected, stored as finished with the metrics.
  const auto dir = FreshDir("remote_disconnect");
  RunningService server(Options(dir));
  std::string job_id;
  {
    Client c(server.port());
    c.Send(Submit(RemotePaperSim(0.05), "s"));
    job_id = Next(c, {"accepted"})["job_id"];
    Next(c, {"controller_start"});
    for (int k = 0; k < 3; ++k) c.Send(Hover(job_id, Next(c, {"observe"})));
    EXPECT_EQ(Next(c, {"observe"})["tick"], 3);
    c.Close();
  }
  const json stored = StoredResult(server.port(), job_id);
  EXPECT_EQ(stored["state"], "finished");
  const json& vehicle = stored["metrics"]["vehicles"][0];
  EXPECT_EQ(vehicle["status"], "controller_disconnected");
  EXPECT_EQ(vehicle["reason"], "controller_disconnected at t = 0.03 s: the controller connection closed (tick 3)");
  EXPECT_EQ(stored["metrics"]["sim_time_s"], 0.04);  // ticks 0..3 recorded
}

struct BadCommand {
  const char* name;
  std::string command;  // {J} is the job id
  const char* code;
  const char* message;
};

class RemoteBadCommand : public ::testing::TestWithParam<BadCommand> {};

TEST_P(RemoteBadCommand, IsAnsweredWithAnErrorAndEndsTheJobWithControllerError) {
  const BadCommand& bad = GetParam();
  const auto dir = FreshDir(std::string("remote_bad_") + bad.name);
  RunningService server(Options(dir));
  Client c(server.port());
  c.Send(Submit(RemotePaperSim(0.05), "s"));
  const std::string job_id = Next(c, {"accepted"})["job_id"];
  Next(c, {"controller_start"});
  Next(c, {"observe"});
  std::string line = bad.command;
  line.replace(line.find("{J}"), 3, job_id);
  c.SendRaw(line + "\n");
  const json error = Next(c, {"error"});
  EXPECT_EQ(error["id"], 7);
  EXPECT_EQ(error["code"], bad.code);
  EXPECT_EQ(error["message"], bad.message);
  const json result = Next(c, {"result"});
  EXPECT_EQ(result["state"], "finished");
  const json& vehicle = result["metrics"]["vehicles"][0];
  EXPECT_EQ(vehicle["status"], "controller_error");
  EXPECT_EQ(vehicle["reason"], std::string("controller_error at t = 0.00 s: ") + bad.message + " (tick 0)");
  c.Send({{"type", "list"}, {"id", "l"}});
  EXPECT_EQ(Next(c, {"list"})["id"], "l");
}

INSTANTIATE_TEST_SUITE_P(
    Catalogue, RemoteBadCommand,
    ::testing::Values(
        BadCommand{"wrong_count",
                   R"({"type":"command","id":7,"job_id":"{J}","trial":0,"tick":0,"commands":[[0,0,0,14.715],[0,0,0,1]]})",
                   "bad_field",
                   "command.commands: expected 1 command (one per vehicle of the observe, in its order), got 2"},
        BadCommand{"not_a_number",
                   R"({"type":"command","id":7,"job_id":"{J}","trial":0,"tick":0,"commands":[[0,0,0,"x"]]})",
                   "bad_field", R"(command.commands[0][3]: expected a number, got "x")"},
        BadCommand{"null_value", R"({"type":"command","id":7,"job_id":"{J}","trial":0,"tick":0,"commands":[[0,null,0,1]]})",
                   "bad_field", "command.commands[0][1]: expected a number, got null"},
        BadCommand{"three_values", R"({"type":"command","id":7,"job_id":"{J}","trial":0,"tick":0,"commands":[[0,0,1]]})",
                   "bad_field", "command.commands[0]: expected an array of 4 numbers, got 3 values"},
        BadCommand{"wrong_tick", R"({"type":"command","id":7,"job_id":"{J}","trial":0,"tick":5,"commands":[[0,0,0,1]]})",
                   "bad_field", "command.tick: expected 0 (the observe's), got 5"},
        BadCommand{"wrong_trial", R"({"type":"command","id":7,"job_id":"{J}","trial":1,"tick":0,"commands":[[0,0,0,1]]})",
                   "bad_field", "command.trial: expected 0 (the observe's), got 1"},
        BadCommand{"unknown_field",
                   R"({"type":"command","id":7,"job_id":"{J}","trial":0,"tick":0,"commands":[[0,0,0,1]],"extra":1})",
                   "unknown_field", R"(command: unknown field "extra")"},
        BadCommand{"missing_tick", R"({"type":"command","id":7,"job_id":"{J}","trial":0,"commands":[[0,0,0,1]]})",
                   "missing_field", "command.tick: missing required field"}),
    [](const ::testing::TestParamInfo<BadCommand>& param_info) { return std::string(param_info.param.name); });

TEST(RemoteLockstep, ASecondConnectionAttachesAndDrivesTheJob) {
  const auto dir = FreshDir("remote_attach");
  RunningService server(Options(dir));
  Client submitter(server.port());
  submitter.Send(Submit(RemotePaperSim(0.05), "s", "attach"));
  const std::string job_id = Next(submitter, {"accepted"})["job_id"];
  submitter.Send({{"type", "status"}, {"id", "st"}, {"job_id", job_id}});
  EXPECT_EQ(Next(submitter, {"status"})["jobs"][0]["state"], "queued");  // until a controller attaches
  Client controller(server.port());
  controller.Send({{"type", "attach"}, {"id", "a"}, {"job_id", job_id}});
  const json attached = Next(controller, {"attached"});
  EXPECT_EQ(attached, json({{"type", "attached"}, {"id", "a"}, {"job_id", job_id}}));
  const json start = Next(controller, {"controller_start"});
  EXPECT_EQ(start["id"], "a");
  // A third connection cannot take it over; the submitter cannot command it.
  Client other(server.port());
  other.Send({{"type", "attach"}, {"id", 1}, {"job_id", job_id}});
  EXPECT_EQ(Next(other, {"error"})["message"], "attach.job_id: job '" + job_id + "' already has a controller connection");
  submitter.Send({{"type", "command"}, {"id", 2}, {"job_id", job_id}, {"trial", 0}, {"tick", 0},
                  {"commands", {{0, 0, 0, kHoverThrustN}}}});
  EXPECT_EQ(Next(submitter, {"error"})["message"],
            "command.job_id: this connection is not the controller connection of job '" + job_id + "'");
  int observes = 0;
  const json on_controller = FlyHover(controller, job_id, &observes);
  EXPECT_EQ(observes, 20);
  EXPECT_EQ(on_controller["id"], "a");
  EXPECT_EQ(on_controller["state"], "finished");
  const json on_submitter = Next(submitter, {"result"});
  EXPECT_EQ(on_submitter["id"], "s");
  EXPECT_EQ(on_submitter["metrics"], on_controller["metrics"]);
  EXPECT_FALSE(on_submitter["metrics"]["vehicles"][0]["status"].get<std::string>().starts_with("controller_"));
  // An ended job takes no attach.
  other.Send({{"type", "attach"}, {"id", 3}, {"job_id", job_id}});
  EXPECT_EQ(Next(other, {"error"})["message"], "attach.job_id: job '" + job_id + "' has ended (finished)");
}

TEST(RemoteLockstep, AttachIsRefusedWhereItCannotApply) {
  const auto dir = FreshDir("remote_attach_errors");
  RunningService server(Options(dir));
  Client c(server.port());
  c.Send({{"type", "attach"}, {"id", 1}, {"job_id", "nope"}});
  json e = Next(c, {"error"});
  EXPECT_EQ(e["code"], "unknown_job");
  EXPECT_EQ(e["message"], "attach.job_id: no job 'nope'");
  c.Send(Submit(LocalPaperSim(0.05), "local", "attach"));
  e = Next(c, {"error"});
  EXPECT_EQ(e["code"], "bad_field");
  EXPECT_EQ(e["message"],
            "submit.options.controller: \"attach\" needs a vehicle with controller type remote; the scenario has none");
  // A submitter-driven remote job: nobody else may attach.
  c.Send(Submit(RemotePaperSim(0.05), "mine"));
  const std::string job_id = Next(c, {"accepted"})["job_id"];
  Client other(server.port());
  other.Send({{"type", "attach"}, {"id", 2}, {"job_id", job_id}});
  e = Next(other, {"error"});
  EXPECT_EQ(e["code"], "bad_field");
  EXPECT_EQ(e["message"], "attach.job_id: job '" + job_id +
                              "' is driven by its submitting connection (options.controller \"submitter\")");
  FlyHover(c, job_id);
  // A job without remote vehicles.
  c.Send(Submit(LocalPaperSim(0.05), "plain"));
  const std::string plain = Next(c, {"accepted"})["job_id"];
  other.Send({{"type", "attach"}, {"id", 3}, {"job_id", plain}});
  const json refused = Next(other, {"error"});
  // Either still running or already ended: both refuse.
  const std::string message = refused["message"];
  EXPECT_TRUE(message == "attach.job_id: job '" + plain + "' has no remote vehicles (controller type remote)" ||
              message == "attach.job_id: job '" + plain + "' has ended (finished)")
      << message;
}

TEST(RemoteLockstep, AJobWaitingOnItsControllerDoesNotHoldUpOthers) {
  // One worker; the remote job waits on a client that never answers, and a
  // plain job submitted after it still runs to the end.
  const auto dir = FreshDir("remote_others");
  RunningService server(Options(dir, 60000));
  Client remote(server.port());
  remote.Send(Submit(RemotePaperSim(0.05), "r"));
  const std::string remote_job = Next(remote, {"accepted"})["job_id"];
  Next(remote, {"controller_start"});
  Next(remote, {"observe"});
  Client plain(server.port());
  plain.Send(Submit(LocalPaperSim(0.25), "p", "submitter"));
  Next(plain, {"accepted"});
  const json result = Next(plain, {"result"});
  EXPECT_EQ(result["state"], "finished");
  remote.Send({{"type", "status"}, {"id", "st"}, {"job_id", remote_job}});
  EXPECT_EQ(Next(remote, {"status"})["jobs"][0]["state"], "running");
  // A cancel wakes the waiting lockstep at once.
  remote.Send({{"type", "cancel"}, {"id", "c"}, {"job_id", remote_job}});
  EXPECT_EQ(Next(remote, {"cancelled"})["job_id"], remote_job);
  EXPECT_EQ(Next(remote, {"result"})["state"], "cancelled");
}

TEST(RemoteLockstep, MonteCarloTrialsRunOneAfterAnotherOnTheControllerConnection) {
  const auto dir = FreshDir("remote_mc");
  RunningService server(Options(dir));
  Client c(server.port());
  const std::string mc =
      "montecarlo:\n  trials: 3\n  base_seed: 1\n  parameters:\n"
      "    - {path: \"vehicles[*].body.mass_kg\", distribution: uniform, relative: true, low: -0.1, high: 0.1}\n";
  c.Send(Submit(RemotePaperSim(0.05, mc), "m", "submitter", "montecarlo"));
  const std::string job_id = Next(c, {"accepted"})["job_id"];
  std::vector<int> trials;
  std::vector<double> masses;
  int observes = 0;
  json result;
  for (;;) {
    const json m = Next(c, {"observe", "controller_start", "result"});
    if (m["type"] == "result" || m.is_null()) {
      result = m;
      break;
    }
    if (m["type"] == "controller_start") {
      trials.push_back(m["trial"]);
      EXPECT_EQ(m["variant"], 0);
      masses.push_back(m["vehicles"][0]["setup"]["mass_kg"]);
      continue;
    }
    ++observes;
    EXPECT_EQ(m["trial"], trials.back());
    json command = Hover(job_id, m);
    command["commands"][0][3] = masses.back() * 9.81;
    c.Send(command);
  }
  EXPECT_EQ(trials, std::vector<int>({0, 1, 2}));
  EXPECT_EQ(observes, 60);
  EXPECT_NE(masses[0], masses[1]);  // each trial's own believed model
  EXPECT_EQ(result["state"], "finished");
  EXPECT_EQ(result["metrics"]["trials"], 3);
  EXPECT_EQ(result["metrics"]["per_variant"][0]["trials"], 3);
}

TEST(RemoteLockstep, ASubmitterThatLeavesBeforeItsControllerAttachesCancelsTheJob) {
  const auto dir = FreshDir("remote_attach_gone");
  RunningService server(Options(dir));
  std::string job_id;
  {
    Client c(server.port());
    c.Send(Submit(RemotePaperSim(0.05), "s", "attach"));
    job_id = Next(c, {"accepted"})["job_id"];
    c.Close();
  }
  const json stored = StoredResult(server.port(), job_id);
  EXPECT_EQ(stored["state"], "cancelled");
  EXPECT_EQ(stored["error"], "the client disconnected before the job ran");
}

}  // namespace
}  // namespace servobench::server
