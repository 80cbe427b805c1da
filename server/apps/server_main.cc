// servobench-server: serves scenario runs to `servobench submit` clients.
//   servobench-server [--listen ADDR:PORT] [--workers N] [--data-dir DIR] [--token-file FILE]
//                     [--plugin-dir DIR] [--http ADDR:PORT] [limits...]
// Protocol: server/PROTOCOL.md. Behaviour (scheduling, durability,
// shutdown): server/service/include/servobench/server/service/service.h.
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>

#include "servobench/common/result.h"
#include "servobench/controllers/controller.h"
#include "servobench/server/http/http_server.h"
#include "servobench/server/plugin/plugin_loader.h"
#include "servobench/server/service/service.h"
#include "servobench/server/scenario/text_file.h"

namespace {

struct ListenAddress {
  std::string host;
  std::uint16_t port = 0;
};

// "HOST:PORT", "[v6]:PORT" or "HOST" (default_port).
servobench::Result<ListenAddress> SplitListen(const std::string& text, std::uint16_t default_port) {
  ListenAddress out{text, default_port};
  std::string p;
  if (!text.empty() && text.front() == '[') {
    const auto close = text.find(']');
    if (close == std::string::npos) return servobench::Error("--listen " + text + ": missing ']'");
    out.host = text.substr(1, close - 1);
    if (close + 1 < text.size()) {
      if (text[close + 1] != ':') return servobench::Error("--listen " + text + ": expected ':' after ']'");
      p = text.substr(close + 2);
    }
  } else if (const auto colon = text.rfind(':'); colon != std::string::npos) {
    out.host = text.substr(0, colon);
    p = text.substr(colon + 1);
  }
  if (!p.empty()) {
    char* end = nullptr;
    const long v = std::strtol(p.c_str(), &end, 10);
    if (*end != '\0' || v < 0 || v > 65535) {
      return servobench::Error("--listen " + text + ": port must be in [0, 65535], got '" + p + "'");
    }
    out.port = static_cast<std::uint16_t>(v);
  }
  return out;
}
// What the command line sets besides ServiceOptions.
struct CommandLine {
  servobench::server::ServiceOptions options;
  bool no_resume = false;
  std::string listen = "127.0.0.1:7878";
  std::string token_file;
  std::string data_dir;
  std::string plugin_dir;
  std::string http_listen;
};

// Where the server listens, what it stores and loads, and how it resumes.
void AddOptions(CLI::App& app, CommandLine& cli) {
  app.add_option("--listen", cli.listen,
                 "ADDR:PORT to listen on; port 0 picks a free one (printed). A non-loopback address needs --token-file")
      ->capture_default_str();
  app.add_option("--workers", cli.options.workers, "Worker threads running jobs (0: one per core)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  app.add_option("--data-dir", cli.data_dir, "Directory of the result store (results.sqlite3); created if missing")
      ->capture_default_str();
  app.add_option("--token-file", cli.token_file,
                 "File whose first line is the token clients must send in hello (required off loopback)")
      ->check(CLI::ExistingFile);
  app.add_option("--plugin-dir", cli.plugin_dir,
                 "Load every *.so in DIR (sorted) at start-up: controller plugins built against this servobench's\n"
                 "headers (docs/controllers.md). Each plugin and the types it registered are printed; a plugin that\n"
                 "fails to load stops the server (exit 2). Example: --plugin-dir /opt/servobench/plugins");
  app.add_option("--http", cli.http_listen,
                 "Also serve the web dashboard and its JSON API on ADDR:PORT (HTTP; docs/service.md, \"Web\n"
                 "dashboard\"), on the same store. Loopback needs no login; any other address needs --token-file\n"
                 "(a login page, or Authorization: Bearer TOKEN). Example: --http 127.0.0.1:8080");
  app.add_flag("--no-resume", cli.no_resume,
               "Do not run again the detached jobs a previous server left queued or running (killed, crashed or\n"
               "shut down): mark them interrupted instead. Default: they are queued again at start-up, in their\n"
               "submission order, and rerun from the start (runs are deterministic: the same result)");
  app.add_option("--max-attempts", cli.options.max_attempts,
                 "Resumed jobs: a job that was running when the server stopped this many times is failed instead\n"
                 "of started again (a job that crashes its server is not retried forever)")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
}

// The limits a server puts on each connection and each scenario.
void AddLimitOptions(CLI::App& app, servobench::server::ServiceOptions& options) {
  app.add_option("--max-line-bytes", options.max_line_bytes, "Longest request line; longer: error and disconnect")
      ->check(CLI::Range(std::size_t{1024}, std::size_t{1} << 30))
      ->capture_default_str();
  app.add_option("--max-queued", options.max_queued_per_connection, "Queued + running jobs per connection")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--line-timeout-s", options.line_timeout_s,
                 "Seconds a client may take to finish a line it started; a client that sends half a line and\n"
                 "stalls gets a `timeout` error and is disconnected (0: no limit)")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
  app.add_option("--idle-timeout-s", options.idle_timeout_s,
                 "Seconds a connection with no queued or running job may stay silent before it is closed with a\n"
                 "`timeout` error (0: no limit); a client waiting for its job's result is never idle")
      ->check(CLI::Range(0.0, 86400.0 * 365))
      ->capture_default_str();
  app.add_option("--max-output-bytes", options.max_output_bytes,
                 "Replies and events a client may leave unread in the server (beyond the kernel's socket buffers);\n"
                 "a client that reads nothing back is disconnected when it exceeds this")
      ->check(CLI::Range(std::size_t{65536}, std::size_t{1} << 34))
      ->capture_default_str();
  app.add_option("--controller-timeout-ms", options.controller_timeout_ms,
                 "Remote controllers (controller type remote, PROTOCOL.md): milliseconds the server waits for the\n"
                 "command of one lockstep tick; past it the job's remote vehicles end with controller_timeout")
      ->check(CLI::Range(1, 3600000))
      ->capture_default_str();
  app.add_option("--max-scenario-bytes", options.limits.max_scenario_bytes, "Largest scenario YAML")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 30))
      ->capture_default_str();
  app.add_option("--max-vehicles", options.limits.max_vehicles, "Most vehicles in one scenario")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--max-trials", options.limits.max_trials, "Most Monte Carlo trials in one job")
      ->check(CLI::Range(1, 10000000))
      ->capture_default_str();
  app.add_option("--max-duration-s", options.limits.max_duration_s, "Longest mission (simulated seconds)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
}

// The token of --token-file into `options`.
servobench::Status ReadToken(const std::string& token_file, servobench::server::ServiceOptions& options) {
  if (token_file.empty()) return {};
  const servobench::Result<std::string> line = servobench::server::ReadFirstLine(token_file);
  if (!line) return servobench::Error("--token-file " + token_file + ": cannot read: " + line.error().message);
  if (line->empty()) return servobench::Error("--token-file " + token_file + ": the first line (the token) is empty");
  options.token = *line;
  return {};
}

// Every plugin of --plugin-dir into the global registry, each printed.
servobench::Status LoadPlugins(const std::string& plugin_dir) {
  if (plugin_dir.empty()) return {};
  auto& registry = servobench::controllers::ControllerRegistry::Global();
  const auto plugins = servobench::server::LoadPluginDir(plugin_dir, registry);
  if (!plugins) return servobench::Error("--plugin-dir: " + plugins.error().message);
  if (plugins->empty()) std::printf("servobench-server: no plugins in %s\n", plugin_dir.c_str());
  for (const auto& plugin : *plugins) {
    std::string types;
    for (const auto& name : plugin.types) types += (types.empty() ? "" : ", ") + name;
    std::printf("servobench-server: plugin %s: controller types %s\n", plugin.path.string().c_str(), types.c_str());
  }
  return {};
}

// The dashboard on --http, started; nullptr when not asked for.
servobench::Result<std::unique_ptr<servobench::server::HttpServer>> StartHttp(
    const std::string& http_listen, servobench::server::Service& service) {
  if (http_listen.empty()) return std::unique_ptr<servobench::server::HttpServer>();
  const servobench::Result<ListenAddress> http_address = SplitListen(http_listen, 8080);
  if (!http_address) return servobench::Error("--http: " + http_address.error().message);
  servobench::server::HttpOptions http_options;
  http_options.listen_address = http_address->host;
  http_options.port = http_address->port;
  auto http = std::make_unique<servobench::server::HttpServer>(service, http_options);
  if (const servobench::Status started = http->Start(); !started) return started.error();
  std::printf("servobench-server dashboard on http://%s:%u/\n", http_options.listen_address.c_str(),
              static_cast<unsigned>(http->port()));
  return http;
}

void PrintStarted(const servobench::server::Service& service, const servobench::server::ServiceOptions& options) {
  std::printf("servobench-server listening on %s:%u (data dir %s%s)\n", options.listen_address.c_str(),
              static_cast<unsigned>(service.port()), options.data_dir.string().c_str(),
              options.token.empty() ? "" : ", token required");
  if (service.interrupted_on_start() > 0) {
    std::printf("  %d job(s) left unfinished by a previous server are marked interrupted\n",
                service.interrupted_on_start());
  }
  if (service.resumed_on_start() > 0) {
    std::printf("  %d job(s) left unfinished by a previous server are queued again\n", service.resumed_on_start());
  }
  if (service.given_up_on_start() > 0) {
    std::printf("  %d job(s) failed: the server stopped while they ran %d times\n", service.given_up_on_start(),
                options.max_attempts);
  }
  std::fflush(stdout);
}

// Bad input or a failed start: the error on stderr, exit status 2.
int Fail(const servobench::Error& error) {
  std::fprintf(stderr, "error: %s\n", error.message.c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "servobench-server: runs servobench scenarios for `servobench submit` clients over TCP.\n"
      "One JSON object per line (server/PROTOCOL.md). Jobs run on one worker pool shared by all clients, queued\n"
      "fairly between connections (jobs with remote controllers run on a thread of their own, in lockstep with\n"
      "their client); every result is stored (SQLite, --data-dir) before it is announced, so\n"
      "`servobench result ID` works after a reconnect or a restart. SIGINT/SIGTERM: stop accepting, interrupt\n"
      "the running and queued jobs (stored as interrupted), close the store, exit 0.\n"
      "Controller types: the built-ins, `remote` (a client's own controller, server/PROTOCOL.md) and those of the\n"
      "plugins in --plugin-dir (docs/controllers.md). A scenario names a type; the server opens no file a client\n"
      "names, so only the operator adds types."};
  app.set_version_flag("--version", std::string(servobench::server::kSoftwareVersion));
  CommandLine cli;
  cli.options.handle_signals = true;
  cli.data_dir = cli.options.data_dir.string();
  AddOptions(app, cli);
  AddLimitOptions(app, cli.options);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  servobench::server::ServiceOptions& options = cli.options;
  const servobench::Result<ListenAddress> address = SplitListen(cli.listen, options.port);
  if (!address) return Fail(address.error());
  options.resume = !cli.no_resume;
  options.listen_address = address->host;
  options.port = address->port;
  options.data_dir = cli.data_dir;
  if (const servobench::Status read = ReadToken(cli.token_file, options); !read) return Fail(read.error());
  if (const servobench::Status loaded = LoadPlugins(cli.plugin_dir); !loaded) return Fail(loaded.error());
  servobench::server::Service service(options);
  if (const servobench::Status started = service.Start(); !started) return Fail(started.error());
  const auto http = StartHttp(cli.http_listen, service);
  if (!http) return Fail(http.error());
  PrintStarted(service, options);
  service.Run();
  std::printf("servobench-server: stopped\n");
  return 0;
}
