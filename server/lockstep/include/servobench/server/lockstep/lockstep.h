// The lockstep messages of remote controllers (server/PROTOCOL.md,
// "Remote controllers"), both ways, as a pure library shared by the server
// (which writes controller_start and observe and reads command) and the C++
// client (which reads controller_start and observe and writes command).
//
// Exactness: every double is written as the shortest text that reads back
// to the same double (std::to_chars; a value without a fraction or an
// exponent gets ".0", so -0.0 stays -0.0 and stays a JSON float), and read
// back with the JSON parser's correctly rounded strtod. So the numbers the
// controller sees on the client are bit-identical to the ones the server
// computed, and a law flown remotely gives the same flight as in-process.
// JSON has no NaN or Inf: a non-finite number is written as null and read
// back as a quiet NaN (e.g. the pixels of a feature out of view).
//
// The server's events are written straight into a string (no JSON tree, no
// per-tick allocation once the string has grown to the message size).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "servobench/common/result.h"
#include "servobench/controllers/controller.h"
#include "servobench/server/protocol/protocol.h"

namespace servobench::server::lockstep {

// Shortest round-trip text of x (see above); null for NaN and Inf.
void AppendNumber(std::string& out, double x);

// A remote vehicle as controller_start announces it.
struct StartVehicle {
  int index = 0;                                   // in the scenario's vehicles
  std::string_view name;
  controllers::CommandLevel level = controllers::CommandLevel::kWrench;
  const controllers::ControllerSetup* setup = nullptr;
};

// The server side: the events of one job's controller connection. `id` is
// the id of the submit or attach request they answer.
class EventWriter {
 public:
  EventWriter(const nlohmann::json& id, std::string_view job_id);

  // One line (with its '\n') appended to `out`:
  // {"type":"controller_start","id":..,"job_id":..,"trial":T[,"variant":V],"vehicles":[...]}
  void ControllerStart(std::string& out, std::int64_t trial, std::optional<int> variant,
                       std::span<const StartVehicle> vehicles) const;
  // {"type":"observe","id":..,"job_id":..,"trial":T,"tick":k,"time_s":t,"vehicles":[...]}
  // indices[i] is the scenario index of the vehicle observations[i] belongs to.
  void Observe(std::string& out, std::int64_t trial, std::int64_t tick, double time_s, std::span<const int> indices,
               std::span<const controllers::Observation* const> observations) const;

 private:
  std::string id_and_job_;  // ,"id":..,"job_id":".."
};

// ------------------------------------------------------------ client side

struct ControllerStart {
  std::string job_id;
  std::int64_t trial = 0;
  std::optional<int> variant;  // Monte Carlo jobs
  struct Vehicle {
    int index = 0;
    std::string name;
    controllers::CommandLevel level = controllers::CommandLevel::kWrench;
    controllers::ControllerSetup setup;
  };
  std::vector<Vehicle> vehicles;
};
// A controller_start event; an Error naming the field otherwise
// ("controller_start.vehicles[0].setup.mass_kg: expected a number, got \"x\"").
[[nodiscard]] Result<ControllerStart> ReadControllerStart(const nlohmann::json& message);

// The observations of one observe event, decoded into storage kept from
// tick to tick (the spans of each Observation point into it).
class ObserveReader {
 public:
  // Reads one observe event; levels[i] is the command level of the i-th
  // vehicle of the last controller_start (for Observation::last_command).
  Status Read(const nlohmann::json& message);
  // The fast path for a line exactly as EventWriter::Observe writes it
  // (its key order, no whitespace): decodes it without a JSON tree and
  // returns true. Anything else (another layout, a number out of range)
  // returns false, and the caller reads the line with Read, which accepts
  // any layout and names what is wrong.
  bool ReadLine(std::string_view line);
  void SetLevels(const ControllerStart& start);

  [[nodiscard]] std::int64_t trial() const { return trial_; }
  [[nodiscard]] std::int64_t tick() const { return tick_; }
  [[nodiscard]] double time_s() const { return time_s_; }
  [[nodiscard]] std::size_t size() const { return count_; }
  // The scenario index of the i-th vehicle of this tick, and its observation.
  [[nodiscard]] int index(std::size_t i) const { return vehicles_[i].index; }
  [[nodiscard]] const controllers::Observation& observation(std::size_t i) const { return vehicles_[i].observation; }

 private:
  struct Vehicle {
    int index = 0;
    std::vector<controllers::FeatureSample> features;
    std::vector<controllers::FeatureGoal> desired;
    controllers::Observation observation;
  };
  std::int64_t trial_ = 0;
  std::int64_t tick_ = 0;
  double time_s_ = 0.0;
  std::size_t count_ = 0;
  std::vector<Vehicle> vehicles_;
  std::vector<std::pair<int, controllers::CommandLevel>> levels_;  // scenario index -> level

  controllers::CommandLevel LevelOf(int index) const;
};

// The server's fast path for a command line exactly as AppendCommand
// writes it (key order type, id, job_id, trial, tick, commands; no
// whitespace; ASCII strings without escapes; an integer id in int64 range):
// fills `request` and returns true; any other line returns false and goes
// to protocol::ParseRequest, which reads any layout and names what is wrong.
// What it accepts, ParseRequest accepts with the same values (fuzz-checked).
bool ReadCommandLine(std::string_view line, protocol::Request& request);

// {"type":"command","id":..,"job_id":..,"trial":T,"tick":k,"commands":[[4 numbers],...]}\n appended to `out`.
void AppendCommand(std::string& out, const nlohmann::json& id, std::string_view job_id, std::int64_t trial,
                   std::int64_t tick, std::span<const controllers::Command> commands);

}  // namespace servobench::server::lockstep
