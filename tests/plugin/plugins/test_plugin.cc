// Test plugins for the loader (tests/plugin/CMakeLists.txt builds one
// library per variant of this file, chosen by a compile definition):
//   (none)                          registers test_hover (velocity level: commands zero velocity)
//   TEST_PLUGIN_ABI_VERSION=N       the same, built as if against a servobench of ABI version N
//   TEST_PLUGIN_FOREIGN_SIGNATURE   the entry points written by hand, with another build signature
//   TEST_PLUGIN_TYPE_NAME="name"    registers its type under `name` (a taken or reserved one)
//   TEST_PLUGIN_SECOND_NAME="name"  registers test_hover, then a second type `name`
//   TEST_PLUGIN_REGISTERS_NONE      its registration function registers nothing
//   TEST_PLUGIN_THROWS              its registration function throws
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

#include "servobench/controllers/plugin.h"

#ifdef TEST_PLUGIN_ABI_VERSION
#undef SERVOBENCH_PLUGIN_ABI_VERSION
#define SERVOBENCH_PLUGIN_ABI_VERSION TEST_PLUGIN_ABI_VERSION
#endif
#ifndef TEST_PLUGIN_TYPE_NAME
#define TEST_PLUGIN_TYPE_NAME "test_hover"
#endif

namespace {

namespace ctl = servobench::controllers;

class Hover final : public ctl::Controller {
 public:
  servobench::Status Reset(const ctl::ControllerSetup&) override { return {}; }
  const ctl::Command& Step(const ctl::Observation&) override { return command_; }

 private:
  ctl::Command command_{ctl::CommandLevel::kVelocity, Eigen::Vector4d::Zero()};
};

[[maybe_unused]] ctl::ControllerType HoverType(std::string name) {
  ctl::ControllerType t;
  t.name = std::move(name);
  t.summary = "test plugin: holds still (zero velocity)";
  t.level = ctl::CommandLevel::kVelocity;
  t.create = [](const ctl::ControllerConfig&) -> servobench::Result<std::unique_ptr<ctl::Controller>> {
    return std::unique_ptr<ctl::Controller>(std::make_unique<Hover>());
  };
  return t;
}

servobench::Status RegisterTestTypes(ctl::ControllerRegistry& registry) {
#if defined(TEST_PLUGIN_THROWS)
  (void)registry;
  throw std::runtime_error("test plugin throws");
#elif defined(TEST_PLUGIN_REGISTERS_NONE)
  (void)registry;
  return {};
#else
  if (servobench::Status s = registry.Register(HoverType(TEST_PLUGIN_TYPE_NAME)); !s) return s;
#ifdef TEST_PLUGIN_SECOND_NAME
  if (servobench::Status s = registry.Register(HoverType(TEST_PLUGIN_SECOND_NAME)); !s) return s;
#endif
  return {};
#endif
}

}  // namespace

#ifdef TEST_PLUGIN_FOREIGN_SIGNATURE
SERVOBENCH_PLUGIN_EXPORT int servobench_plugin_abi_version(void) { return SERVOBENCH_PLUGIN_ABI_VERSION; }
SERVOBENCH_PLUGIN_EXPORT const char* servobench_plugin_build_signature(void) { return "test-compiler 0.0"; }
SERVOBENCH_PLUGIN_EXPORT void servobench_plugin_register(ctl::ControllerRegistry* registry, servobench::Status* status) {
  *status = RegisterTestTypes(*registry);
}
#else
SERVOBENCH_PLUGIN(RegisterTestTypes);
#endif
