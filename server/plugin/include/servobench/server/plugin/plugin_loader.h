// Loading controller plugins (controllers/include/servobench/controllers/plugin.h)
// into a ControllerRegistry: `servobench run|mc|submit --plugin LIB.so` and
// `servobench-server --plugin-dir DIR` call these before any scenario is read.
//
// LoadPlugin checks, in order, and stops at the first failure with an Error
// whose message starts with the path as given:
//   the file exists and is a regular file        "LIB.so: no such file"
//   dlopen(RTLD_NOW | RTLD_LOCAL) succeeds        "LIB.so: cannot load as a shared library: <dlerror>"
//   it exports servobench_plugin_abi_version      "LIB.so: not a servobench plugin: no symbol ..."
//   the version is SERVOBENCH_PLUGIN_ABI_VERSION  "LIB.so: plugin ABI version 7, this servobench speaks 3; ..."
//   its build signature equals the host's         "LIB.so: built with another compiler, library or flags ..."
//   it exports servobench_plugin_register         "LIB.so: not a servobench plugin: no symbol ..."
//   the registration succeeds and registers at least one type, none of
//   them taken (a built-in, another plugin's, `remote`)
//                                                 "LIB.so: registering its controller types: <reason>"
// A plugin's types are registered all or none: they go to a scratch
// registry first and into `registry` only when every name is free. A plugin
// that failed is unloaded again; one that registered stays loaded for the
// life of the process (the registry holds its functions).
//
// Not thread-safe: call at start-up, before episodes run (controller.h).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "servobench/common/result.h"
#include "servobench/controllers/controller.h"

namespace servobench::server {

struct LoadedPlugin {
  std::filesystem::path path;
  std::vector<std::string> types;  // the controller types it registered, sorted
};

[[nodiscard]] Result<LoadedPlugin> LoadPlugin(const std::filesystem::path& path,
                                              controllers::ControllerRegistry& registry);

// Every regular file (or link to one) named *.so in `dir`, in sorted order;
// stops at the first that fails (the ones before it stay registered).
// "DIR: no such directory" when `dir` is not a directory; an empty
// directory loads nothing.
[[nodiscard]] Result<std::vector<LoadedPlugin>> LoadPluginDir(const std::filesystem::path& dir,
                                                              controllers::ControllerRegistry& registry);

}  // namespace servobench::server
