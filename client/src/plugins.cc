#include "servobench/client/plugins.h"

#include <algorithm>
#include <mutex>
#include <set>
#include <system_error>

#include "servobench/controllers/controller.h"
#include "servobench/server/plugin/plugin_loader.h"

namespace servobench::client {

namespace ctl = servobench::controllers;

Status LoadPlugins(const std::vector<std::filesystem::path>& plugins) {
  static std::mutex mutex;
  static std::set<std::filesystem::path> loaded;
  const std::lock_guard<std::mutex> lock(mutex);
  for (const std::filesystem::path& plugin : plugins) {
    std::error_code ec;
    const std::filesystem::path canonical = std::filesystem::weakly_canonical(plugin, ec);
    if (!ec && loaded.contains(canonical)) continue;
    const Result<server::LoadedPlugin> one = server::LoadPlugin(plugin, ctl::ControllerRegistry::Global());
    if (!one) return Error("--plugin: " + one.error().message);
    if (!ec) loaded.insert(canonical);
  }
  return {};
}

std::string FormatControllerTypes() {
  const ctl::ControllerRegistry& registry = ctl::ControllerRegistry::Global();
  const std::vector<std::string> names = registry.Names();
  std::size_t width = ctl::kRemoteControllerType.size();
  for (const std::string& name : names) width = std::max(width, name.size());
  auto row = [width](std::string_view name, std::string_view level, std::string_view summary) {
    std::string line(name);
    line.append(width + 2 - name.size(), ' ');
    line += level;
    line.append(level.size() < 17 ? 17 - level.size() : 1, ' ');
    line += summary;
    return line + "\n";
  };
  std::string out = row("TYPE", "COMMAND LEVEL", "SUMMARY");
  for (const std::string& name : names) {
    const ctl::ControllerType* type = registry.Find(name);
    out += row(name, ctl::ToString(type->level), type->summary);
  }
  out += row(ctl::kRemoteControllerType, "(the scenario's)",
             "a client's own controller over the protocol (server/PROTOCOL.md); command: LEVEL in the scenario");
  return out;
}

}  // namespace servobench::client
