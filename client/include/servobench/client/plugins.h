// `--plugin LIB.so` of `servobench run`, `mc`, `submit`, `bench run` and
// `controllers`: controller plugins loaded into the process's registry
// (ControllerRegistry::Global()) before the scenario is read, and the
// listing of the registered types (docs/controllers.md).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "servobench/common/result.h"

namespace servobench::client {

// Loads each plugin (server/plugin/plugin_loader.h) in the given order. A
// file this process already loaded (the same canonical path) is skipped, so
// a command may be run twice in one process. The first failure is an Error
// "--plugin: LIB.so: reason".
Status LoadPlugins(const std::vector<std::filesystem::path>& plugins);

// The registered controller types, one line each ("NAME  LEVEL  SUMMARY",
// sorted, columns aligned), and a last line for `remote`.
std::string FormatControllerTypes();

}  // namespace servobench::client
