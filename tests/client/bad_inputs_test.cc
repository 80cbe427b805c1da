// The bad-input catalogue (tests/bad_inputs/, README there): every malformed
// scenario, request line and flight log, each with the exact error the user
// must see. The promise is that bad input gets a clear error naming what is
// wrong, the same through every door: so each scenario goes through the
// `servobench run` binary (exit code and stderr line) and through a running
// service (the error reply's code and message), and each request line
// through the service, which must keep serving afterwards unless the code is
// one that closes the connection.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/server/protocol/protocol.h"
#include "servobench/server/service/service.h"
#include "servobench/estimation/flight_log.h"
#include <span>

#include "servobench/estimation/ulog.h"
#include "servobench/server/scenario/suite.h"
#include "files.h"
#include "loopback_client.h"
#include "running_service.h"
#include "server_process.h"
#include "test_paths.h"

namespace servobench {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using servobench::testing::Client;
using servobench::testing::FreshDir;
using servobench::testing::ReadText;
using servobench::testing::RunningService;
using servobench::testing::ServerProcess;

const fs::path kCatalogue = servobench::testing::SourceDir() / "tests" / "bad_inputs";
constexpr std::size_t kMaxLineBytes = 1024;  // the catalogue's servers (README: oversized_line)
constexpr const char* kToken = "s3cret";

// NAME.expected: "key: value" lines, '#' comments.
using Expected = std::map<std::string, std::string>;
Expected ReadExpected(const fs::path& path) {
  Expected out;
  std::istringstream in(ReadText(path));
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto colon = line.find(": ");
    if (colon == std::string::npos) {
      ADD_FAILURE() << path << ": not 'key: value': " << line;
      continue;
    }
    out[line.substr(0, colon)] = line.substr(colon + 2);
  }
  return out;
}

// The inputs of one kind, each with its .expected (a missing one is a failure).
std::vector<std::pair<fs::path, Expected>> Cases(const std::string& kind, const std::string& ext) {
  std::vector<std::pair<fs::path, Expected>> cases;
  const fs::path dir = kCatalogue / kind;
  if (!fs::is_directory(dir)) return cases;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ext) continue;
    fs::path expected = entry.path();
    expected.replace_extension(".expected");
    if (!fs::exists(expected)) {
      ADD_FAILURE() << entry.path() << " has no " << expected.filename();
      continue;
    }
    cases.emplace_back(entry.path(), ReadExpected(expected));
  }
  std::sort(cases.begin(), cases.end());
  return cases;
}

bool HasLine(const std::string& text, const std::string& line) {
  std::istringstream in(text);
  std::string l;
  while (std::getline(in, l))
    if (l == line) return true;
  return false;
}

// ------------------------------------------------------------ the CLI

struct CliResult {
  int exit_code = -1;
  std::string stderr_text;
};

// `servobench ARGS` in `dir`, stdout discarded, stderr captured.
CliResult RunCli(const fs::path& dir, const std::string& args) {
  const std::string command =
      "cd '" + dir.string() + "' && timeout 120 '" + servobench::testing::BuiltExecutable("client/servobench") + "' " + args + " 2>&1 >/dev/null";
  CliResult result;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return result;
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) result.stderr_text.append(buffer, n);
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

// ------------------------------------------------------------ the service

// The catalogue's servers: one worker on a free port.
server::ServiceOptions CatalogueServer(const fs::path& data_dir, std::string token, std::size_t max_line_bytes) {
  server::ServiceOptions options;
  options.port = 0;
  options.workers = 1;
  options.data_dir = data_dir;
  options.token = std::move(token);
  options.max_line_bytes = max_line_bytes;
  return options;
}

class BadInputs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    data_dir_ = new fs::path(FreshDir("bad_inputs"));
    open_ = new RunningService(CatalogueServer(*data_dir_ / "open", "", kMaxLineBytes));
    token_ = new RunningService(CatalogueServer(*data_dir_ / "token", kToken, kMaxLineBytes));
    // Scenarios are submitted with the default line limit (a scenario line is
    // easily longer than the 1024 bytes of the request cases).
    scenarios_ = new RunningService(
        CatalogueServer(*data_dir_ / "scenarios", "", server::protocol::kDefaultMaxLineBytes));
  }
  static void TearDownTestSuite() {
    delete open_;
    delete token_;
    delete scenarios_;
    fs::remove_all(*data_dir_);
    delete data_dir_;
  }
  static fs::path* data_dir_;
  static RunningService* open_;
  static RunningService* token_;
  static RunningService* scenarios_;
};
fs::path* BadInputs::data_dir_ = nullptr;
RunningService* BadInputs::open_ = nullptr;
RunningService* BadInputs::token_ = nullptr;
RunningService* BadInputs::scenarios_ = nullptr;

bool HasMonteCarloSections(const std::string& yaml) {
  std::istringstream in(yaml);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("montecarlo:", 0) == 0 || line.rfind("variants:", 0) == 0) return true;
  return false;
}

// ------------------------------------------------------------ scenarios

TEST_F(BadInputs, CatalogueHasAtLeastFortyEntries) {
  // The issue's floor, and a guard against a catalogue that silently shrinks.
  const std::size_t total =
      Cases("scenario", ".yaml").size() + Cases("request", ".jsonl").size() + Cases("log", ".csv").size() +
      Cases("ulog", ".ulg").size() + Cases("suite", ".yaml").size();
  EXPECT_GE(total, 40u);
}

// A case's `plugin: PATH` (a controller plugin, PATH in the build tree):
// the CLI loads it with --plugin, the server from its --plugin-dir.
fs::path CasePlugin(const Expected& expected) { return servobench::testing::BuildDir() / expected.at("plugin"); }

TEST_F(BadInputs, EveryScenarioIsRejectedByTheCliWithItsMessage) {
  const auto cases = Cases("scenario", ".yaml");
  ASSERT_FALSE(cases.empty());
  for (const auto& [path, expected] : cases) {
    SCOPED_TRACE(path.filename().string());
    const std::string plugin = expected.count("plugin") ? "--plugin '" + CasePlugin(expected).string() + "' " : "";
    const CliResult r = RunCli(path.parent_path(), "run " + plugin + "'" + path.filename().string() + "' -q");
    EXPECT_EQ(std::to_string(r.exit_code), expected.at("exit"));
    EXPECT_TRUE(HasLine(r.stderr_text, expected.at("stderr")))
        << "expected the line\n  " << expected.at("stderr") << "\ngot\n  " << r.stderr_text;
  }
}

TEST_F(BadInputs, EveryScenarioIsRejectedByTheServerWithItsMessage) {
  ASSERT_TRUE(scenarios_->started());
  Client plain(scenarios_->port());
  // The cases that need a plugin go to a servobench-server process that
  // loaded it (--plugin-dir): this process's registry has the built-ins only.
  const auto cases = Cases("scenario", ".yaml");
  const fs::path plugin_dir = *data_dir_ / "plugins";
  for (const auto& [path, expected] : cases) {
    if (!expected.count("plugin")) continue;
    fs::create_directories(plugin_dir);
    const fs::path link = plugin_dir / CasePlugin(expected).filename();
    if (!fs::exists(link)) fs::create_symlink(CasePlugin(expected), link);
  }
  std::unique_ptr<ServerProcess> with_plugins;
  std::unique_ptr<Client> plugin_client;
  if (fs::exists(plugin_dir)) {
    with_plugins = std::make_unique<ServerProcess>(std::vector<std::string>{
        "--plugin-dir", plugin_dir.string(), "--data-dir", (*data_dir_ / "with_plugins").string(), "--workers", "1"});
    ASSERT_TRUE(with_plugins->started()) << with_plugins->stderr_text();
    plugin_client = std::make_unique<Client>(with_plugins->port());
  }
  for (const auto& [path, expected] : cases) {
    SCOPED_TRACE(path.filename().string());
    Client& c = expected.count("plugin") ? *plugin_client : plain;
    const std::string yaml = ReadText(path);
    json submit = {{"type", "submit"}, {"id", path.stem().string()}, {"scenario", yaml}};
    if (HasMonteCarloSections(yaml)) submit["kind"] = "montecarlo";
    c.SendRaw(submit.dump() + "\n");
    const auto line = c.ReadLine(60.0);
    ASSERT_TRUE(line.has_value()) << "no reply (the server stalled or closed)";
    const json reply = json::parse(*line);
    EXPECT_EQ(reply.value("type", ""), "error") << *line;
    EXPECT_EQ(reply.value("id", json()), json(path.stem().string()));
    EXPECT_EQ(reply.value("code", ""), expected.at("code"));
    EXPECT_EQ(reply.value("message", ""), expected.at("message"));
  }
}

// ------------------------------------------------------------ requests

TEST_F(BadInputs, EveryRequestGetsItsErrorAndTheServerKeepsServing) {
  ASSERT_TRUE(open_->started() && token_->started());
  const auto cases = Cases("request", ".jsonl");
  ASSERT_FALSE(cases.empty());
  for (const auto& [path, expected] : cases) {
    SCOPED_TRACE(path.filename().string());
    const bool with_token = expected.count("server") && expected.at("server") == "token";
    Client c(with_token ? token_->port() : open_->port());
    c.SendRaw(ReadText(path) + "\n");
    const auto line = c.ReadLine(30.0);
    ASSERT_TRUE(line.has_value()) << "no reply";
    const json reply = json::parse(*line);
    EXPECT_EQ(reply.value("type", ""), "error") << *line;
    EXPECT_EQ(reply.value("code", ""), expected.at("code"));
    EXPECT_EQ(reply.value("message", ""), expected.at("message"));
    EXPECT_EQ(reply.value("id", json()).dump(), expected.at("id"));
    // Closing codes close; after any other error the same connection serves on.
    if (expected.at("closes") == "true") {
      bool closed = false;
      EXPECT_FALSE(c.ReadLine(10.0, &closed).has_value());
      EXPECT_TRUE(closed) << "the connection stayed open";
    } else {
      c.SendRaw(R"({"type":"list","id":"still-there","limit":1})" "\n");
      const auto next = c.ReadLine(30.0);
      ASSERT_TRUE(next.has_value()) << "the connection does not serve after the error";
      const json j = json::parse(*next);
      EXPECT_EQ(j.value("id", json()), json("still-there")) << *next;
      EXPECT_EQ(j.value("type", ""), "list") << *next;
    }
  }
}

// ------------------------------------------------------------ flight logs

TEST_F(BadInputs, EveryFlightLogIsRejectedWithItsMessage) {
  // The reader itself (named as the command names the file), and
  // `servobench identify NAME.csv`, the command that reads logs.
  const auto cases = Cases("log", ".csv");
  ASSERT_FALSE(cases.empty());
  for (const auto& [path, expected] : cases) {
    SCOPED_TRACE(path.filename().string());
    const auto read = estimation::ParseFlightLogCsv(ReadText(path), path.filename().string());
    EXPECT_FALSE(read.log.has_value());
    EXPECT_EQ(read.error, expected.at("message"));
    if (expected.count("stderr")) {
      const CliResult cli =
          RunCli(path.parent_path(), "identify '" + path.filename().string() + "' --mass-kg 1.5 -q");
      EXPECT_EQ(std::to_string(cli.exit_code), expected.at("exit"));
      EXPECT_TRUE(HasLine(cli.stderr_text, expected.at("stderr")))
          << "expected the line\n  " << expected.at("stderr") << "\ngot\n  " << cli.stderr_text;
    }
  }
}

TEST_F(BadInputs, EveryUlogIsRejectedWithItsMessage) {
  // The reader's own message (it names the file offset), and, where the
  // case says so, what `servobench log info` prints and its exit code.
  const auto cases = Cases("ulog", ".ulg");
  ASSERT_FALSE(cases.empty());
  for (const auto& [path, expected] : cases) {
    SCOPED_TRACE(path.filename().string());
    const std::string bytes = ReadText(path);
    estimation::UlogVisitor visitor;
    const estimation::UlogParseResult r = estimation::ParseUlog(
        std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()), visitor);
    EXPECT_FALSE(r.ok());
    EXPECT_EQ(r.error, expected.at("message"));
    if (expected.count("stderr")) {
      const CliResult cli = RunCli(path.parent_path(), "log info '" + path.filename().string() + "'");
      EXPECT_EQ(std::to_string(cli.exit_code), expected.at("exit"));
      EXPECT_TRUE(HasLine(cli.stderr_text, expected.at("stderr")))
          << "expected the line\n  " << expected.at("stderr") << "\ngot\n  " << cli.stderr_text;
    }
  }
}

TEST_F(BadInputs, EverySuiteFileIsRejectedWithItsMessage) {
  // `servobench suite NAME.yaml` prints the error and exits 2 before
  // anything flies; where the case has a `message`, it is the suite
  // reader's own (ParseSuite), else the file parses and the error is the
  // command's (a scenario it names).
  const auto cases = Cases("suite", ".yaml");
  ASSERT_FALSE(cases.empty());
  for (const auto& [path, expected] : cases) {
    SCOPED_TRACE(path.filename().string());
    const Result<server::Suite> parsed = server::ParseSuite(ReadText(path), path.parent_path(), path.stem().string());
    if (expected.count("message")) {
      ASSERT_FALSE(parsed);
      EXPECT_EQ(parsed.error().message, expected.at("message"));
    } else {
      EXPECT_TRUE(parsed) << parsed.error().message;
    }
    const CliResult cli = RunCli(path.parent_path(), "suite -q '" + path.filename().string() + "'");
    EXPECT_EQ(std::to_string(cli.exit_code), expected.at("exit"));
    EXPECT_TRUE(HasLine(cli.stderr_text, expected.at("stderr")))
        << "expected the line\n  " << expected.at("stderr") << "\ngot\n  " << cli.stderr_text;
  }
}

}  // namespace
}  // namespace servobench
