// The plugin ABI: a shared library that adds controller types to servobench
// (docs/controllers.md, "Plugins"). A plugin defines a registration function
// and names it once with SERVOBENCH_PLUGIN:
//
//   #include "servobench/controllers/plugin.h"
//
//   servobench::Status RegisterMyTypes(servobench::controllers::ControllerRegistry& registry) {
//     servobench::controllers::ControllerType t;
//     t.name = "my_law";
//     ...
//     return registry.Register(std::move(t));
//   }
//   SERVOBENCH_PLUGIN(RegisterMyTypes);
//
// The macro defines the three extern "C" functions the host looks up, in
// this order (server/plugin/plugin_loader.h loads them):
//
//   int servobench_plugin_abi_version(void)
//       SERVOBENCH_PLUGIN_ABI_VERSION as the plugin was compiled. The host
//       refuses a plugin of another version before calling anything else
//       (this function keeps its name and signature in every version).
//   const char* servobench_plugin_build_signature(void)
//       BuildSignature() as the plugin was compiled: compiler, standard
//       library, Eigen and the sizes of the types that cross the boundary.
//       The host refuses a plugin whose signature differs from its own.
//   void servobench_plugin_register(ControllerRegistry* registry, Status* status)
//       Calls the registration function; its Status (or the text of an
//       exception it threw) goes to *status.
//
// Behind the C names the interface is C++ (ControllerType holds
// std::function and std::string, Controller is a virtual class): a plugin
// must be built with the same compiler and standard library as servobench,
// against this servobench's headers, with the flags that change Eigen's
// layout (-march, SERVOBENCH_NATIVE, EIGEN_* defines) the same. The build
// signature catches most mismatches; the rest is the plugin author's promise.
// A plugin calls servobench's own functions (ParamReader, Register, ...)
// from the executable that loads it: it links no servobench library.
//
// Loaded plugins are never unloaded (the registry holds their functions).
#pragma once

#include <cstddef>
#include <exception>
#include <string>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/controllers/controller.h"
#include "servobench/controllers/params.h"

// Bumped whenever controller.h, params.h, result.h or this header change in
// a way a compiled plugin would notice. 2: Validate() and the output writers
// return Status instead of std::optional<std::string> (same symbol names,
// other return type: an old plugin calling one would misread the result).
// 3: IbvsLaw and CascadedPid are built by Create(), which returns a Result;
// their constructors are private and no longer throw (an old plugin would
// call a constructor that skips the checks).
#define SERVOBENCH_PLUGIN_ABI_VERSION 3

namespace servobench::controllers {

// What a plugin's registration function is: it registers one or more types.
using PluginRegisterFunction = Status (*)(ControllerRegistry& registry);

// The names the host looks up (dlsym).
inline constexpr const char* kPluginAbiVersionSymbol = "servobench_plugin_abi_version";
inline constexpr const char* kPluginBuildSignatureSymbol = "servobench_plugin_build_signature";
inline constexpr const char* kPluginRegisterSymbol = "servobench_plugin_register";

// "gcc 12.2.0; libstdc++ 20220819 cxx11-abi 1; eigen 3.4.0 align 16; sizes ..."
// for the translation unit it is compiled in: the host and the plugin each
// compile it, and they must agree.
inline std::string BuildSignature() {
  std::string s;
#if defined(__clang__)
  s += "clang " __clang_version__;
#elif defined(__GNUC__)
  s += "gcc " __VERSION__;
#else
  s += "unknown compiler";
#endif
#if defined(_LIBCPP_VERSION)
  s += "; libc++ " + std::to_string(_LIBCPP_VERSION);
#elif defined(__GLIBCXX__)
  s += "; libstdc++ " + std::to_string(__GLIBCXX__) + " cxx11-abi " + std::to_string(_GLIBCXX_USE_CXX11_ABI);
#endif
  s += "; eigen " + std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
       std::to_string(EIGEN_MINOR_VERSION) + " align " + std::to_string(EIGEN_MAX_STATIC_ALIGN_BYTES);
  auto size = [&s](const char* name, std::size_t bytes, std::size_t align) {
    s += std::string(" ") + name + " " + std::to_string(bytes) + "/" + std::to_string(align);
  };
  s += "; sizes";
  size("Status", sizeof(Status), alignof(Status));
  size("Params", sizeof(Params), alignof(Params));
  size("ControllerType", sizeof(ControllerType), alignof(ControllerType));
  size("ControllerConfig", sizeof(ControllerConfig), alignof(ControllerConfig));
  size("VisualServoOptions", sizeof(VisualServoOptions), alignof(VisualServoOptions));
  size("ControllerSetup", sizeof(ControllerSetup), alignof(ControllerSetup));
  size("Observation", sizeof(Observation), alignof(Observation));
  size("Command", sizeof(Command), alignof(Command));
  size("StepReport", sizeof(StepReport), alignof(StepReport));
  return s;
}

namespace plugin_detail {

// The body of servobench_plugin_register: no exception leaves the plugin.
inline void CallRegister(PluginRegisterFunction fn, ControllerRegistry* registry, Status* status) {
  try {
    *status = fn(*registry);
  } catch (const std::exception& e) {
    *status = Error(std::string("the registration function threw: ") + e.what());
  } catch (...) {
    *status = Error("the registration function threw a non-standard exception");
  }
}

inline const char* BuildSignatureText() {
  static const std::string signature = BuildSignature();
  return signature.c_str();
}

}  // namespace plugin_detail
}  // namespace servobench::controllers

#define SERVOBENCH_PLUGIN_EXPORT extern "C" __attribute__((visibility("default")))

// Defines the plugin's entry points around `register_fn`, a function
// `servobench::Status (servobench::controllers::ControllerRegistry&)`.
// Exactly once per plugin, at namespace scope, followed by a semicolon.
#define SERVOBENCH_PLUGIN(register_fn)                                                                       \
  SERVOBENCH_PLUGIN_EXPORT int servobench_plugin_abi_version(void) { return SERVOBENCH_PLUGIN_ABI_VERSION; } \
  SERVOBENCH_PLUGIN_EXPORT const char* servobench_plugin_build_signature(void) {                             \
    return ::servobench::controllers::plugin_detail::BuildSignatureText();                                   \
  }                                                                                                           \
  SERVOBENCH_PLUGIN_EXPORT void servobench_plugin_register(                                                  \
      ::servobench::controllers::ControllerRegistry* registry, ::servobench::Status* status) {                \
    ::servobench::controllers::plugin_detail::CallRegister(&(register_fn), registry, status);                \
  }                                                                                                           \
  static_assert(true, "SERVOBENCH_PLUGIN(fn) takes a semicolon")
