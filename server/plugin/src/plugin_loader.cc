#include "servobench/server/plugin/plugin_loader.h"

#include <dlfcn.h>

#include <algorithm>
#include <system_error>
#include <utility>

#include "servobench/controllers/plugin.h"

namespace servobench::server {
namespace {

namespace ctl = servobench::controllers;
namespace fs = std::filesystem;

using AbiVersionFunction = int (*)();
using BuildSignatureFunction = const char* (*)();
using RegisterFunction = void (*)(ctl::ControllerRegistry*, Status*);

// A dlopen handle, closed unless released (a plugin that registered stays).
class Library {
 public:
  explicit Library(void* handle) : handle_(handle) {}
  ~Library() {
    if (handle_ != nullptr) dlclose(handle_);
  }
  Library(const Library&) = delete;
  Library& operator=(const Library&) = delete;

  void* Symbol(const char* name) const {
    dlerror();
    return dlsym(handle_, name);
  }
  void Release() { handle_ = nullptr; }

 private:
  void* handle_;
};

std::string Missing(const std::string& where, const char* symbol) {
  return where + ": not a servobench plugin: no symbol " + symbol +
         " (a plugin defines its entry points with SERVOBENCH_PLUGIN(fn), servobench/controllers/plugin.h)";
}

}  // namespace

Result<LoadedPlugin> LoadPlugin(const fs::path& path, ctl::ControllerRegistry& registry) {
  const std::string where = path.string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    if (fs::exists(path, ec)) return Error(where + ": not a regular file");
    return Error(where + ": no such file");
  }
  // A name without '/' would be searched for on the library path: load this file.
  const fs::path file = path.has_parent_path() ? path : fs::path(".") / path;
  dlerror();
  void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* reason = dlerror();
    return Error(where + ": cannot load as a shared library: " + (reason != nullptr ? reason : "unknown error"));
  }
  Library library(handle);

  const auto abi_version = reinterpret_cast<AbiVersionFunction>(library.Symbol(ctl::kPluginAbiVersionSymbol));
  if (abi_version == nullptr) return Error(Missing(where, ctl::kPluginAbiVersionSymbol));
  const int version = abi_version();
  if (version != SERVOBENCH_PLUGIN_ABI_VERSION) {
    return Error(where + ": plugin ABI version " + std::to_string(version) + ", this servobench speaks " +
                 std::to_string(SERVOBENCH_PLUGIN_ABI_VERSION) +
                 "; rebuild the plugin against this servobench's headers");
  }
  const auto signature =
      reinterpret_cast<BuildSignatureFunction>(library.Symbol(ctl::kPluginBuildSignatureSymbol));
  if (signature == nullptr) return Error(Missing(where, ctl::kPluginBuildSignatureSymbol));
  const std::string theirs = signature() != nullptr ? signature() : "";
  const std::string ours = ctl::BuildSignature();
  if (theirs != ours) {
    return Error(where + ": built with another compiler, standard library or flags than this servobench (plugin: " +
                 theirs + "; servobench: " + ours +
                 "); rebuild the plugin with the same compiler against this servobench's headers");
  }
  const auto register_types = reinterpret_cast<RegisterFunction>(library.Symbol(ctl::kPluginRegisterSymbol));
  if (register_types == nullptr) return Error(Missing(where, ctl::kPluginRegisterSymbol));

  LoadedPlugin loaded;
  loaded.path = path;
  {
    // All or none: into a scratch registry first (destroyed before the
    // library is closed: its entries hold the plugin's code).
    ctl::ControllerRegistry scratch;
    Status status;
    register_types(&scratch, &status);
    const std::string failed = where + ": registering its controller types: ";
    if (!status) return Error(failed + status.error().message);
    loaded.types = scratch.Names();
    if (loaded.types.empty()) return Error(failed + "it registered none");
    for (const std::string& name : loaded.types) {
      if (registry.Find(name) != nullptr) return Error(failed + "controller type " + name + " is already registered");
    }
    for (const std::string& name : loaded.types) {
      const Status added = registry.Register(*scratch.Find(name));
      if (!added) return Error(failed + added.error().message);  // not reached: checked above
    }
  }
  library.Release();
  return loaded;
}

Result<std::vector<LoadedPlugin>> LoadPluginDir(const fs::path& dir, ctl::ControllerRegistry& registry) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    if (fs::exists(dir, ec)) return Error(dir.string() + ": not a directory");
    return Error(dir.string() + ": no such directory");
  }
  std::vector<fs::path> files;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->path().extension() != ".so") continue;
    std::error_code type_ec;
    if (fs::is_regular_file(it->path(), type_ec)) files.push_back(it->path());
  }
  if (ec) return Error(dir.string() + ": cannot list the directory: " + ec.message());
  std::sort(files.begin(), files.end());
  std::vector<LoadedPlugin> loaded;
  for (const fs::path& file : files) {
    Result<LoadedPlugin> one = LoadPlugin(file, registry);
    if (!one) return one.error();
    loaded.push_back(std::move(one).value());
  }
  return loaded;
}

}  // namespace servobench::server
