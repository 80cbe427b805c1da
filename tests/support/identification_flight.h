// The steps the closed-loop identification tests share
// (tests/server/identified_closed_loop_test.cc,
// tests/server/gazebo_iris_identification_test.cc): fly an identification
// scenario and keep its flight log as `servobench run --log` writes it and
// `servobench identify` reads it; print what identification found; write
// the identified model file; fly a scenario with that model file instead of
// its inline belief and compare the steady-state image error per segment.
// Header-only, for tests that link servobench::engine, ::report and
// ::estimation.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "servobench/estimation/flight_log.h"
#include "servobench/estimation/identification.h"
#include "servobench/estimation/motor_fit.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/report/outputs.h"
#include "servobench/server/scenario/scenario.h"
#include "files.h"
#include "result_value.h"

namespace servobench::testing {

struct LoggedFlight {
  server::RunMetrics metrics;     // of the identification flight itself
  estimation::FlightLog log;      // read back from the CSV
};

// Flies the (one-vehicle) scenario, which must not crash, writes the flight
// log to dir / csv_name and reads it back. A failure fails the test and throws.
inline LoggedFlight FlyAndLog(const server::Scenario& scenario, const std::filesystem::path& dir,
                              const std::string& csv_name) {
  const server::EpisodeRecording flight = ValueOrFail(server::RunEpisode(scenario));
  if (flight.vehicles.size() != 1u || flight.vehicles[0].crashed) {
    ADD_FAILURE() << scenario.name << ": expected one vehicle that does not crash";
    throw std::runtime_error("identification flight failed");
  }
  LoggedFlight out;
  out.metrics = server::ComputeMetrics(flight, scenario.metrics);
  if (Status error = server::WriteFlightLogCsv(flight.vehicles[0], dir / csv_name); !error) {
    ADD_FAILURE() << error.error().message;
    throw std::runtime_error(error.error().message);
  }
  estimation::FlightLogRead read = estimation::ReadFlightLogCsv(dir / csv_name);
  if (!read.log) {
    ADD_FAILURE() << read.error;
    throw std::runtime_error(read.error);
  }
  out.log = std::move(*read.log);
  return out;
}

inline void PrintIdentified(const estimation::IdentificationResult& r) {
  for (const auto& p : r.parameters)
    std::printf("%-28s %12.6g  std %10.3g  %s %s\n", std::string(estimation::ToString(p.id)).c_str(), p.value, p.std,
                p.identifiable ? "identifiable" : "not identifiable", p.note.c_str());
  std::printf("validation: rms f %.4g m/s^2, R^2 %.4f; rms w_dot %.4g rad/s^2, R^2 %.4f\n",
              r.validation.rms_specific_force_mps2, r.validation.r2_specific_force,
              r.validation.rms_angular_accel_radps2, r.validation.r2_angular_accel);
}

inline void PrintMotorFit(const estimation::MotorFitResult& m) {
  for (int j = 0; j < estimation::kNumMotorParameters; ++j) {
    const auto& p = m.parameters[static_cast<std::size_t>(j)];
    std::printf("motor %-22s %12.6g  std %10.3g  %s %s\n",
                std::string(estimation::ToString(static_cast<estimation::MotorParameterId>(j))).c_str(), p.value,
                p.std, p.identifiable ? "identifiable" : "not identifiable", p.note.c_str());
  }
  std::printf("%s; u0 = %.6g\n", m.message.c_str(), m.command_center);
}

// The believed model in the contract's file format (what `servobench
// identify -o` writes): the mass, the inertia, the mixer's linear thrust map
// and optionally the lag and the yaw coefficient. Extra lines (e.g.
// "identification:\n  log: x.csv\n") go at the end.
struct ModelFile {
  std::string description;
  double mass_kg = 0.0;
  Eigen::Vector3d inertia_kgm2 = Eigen::Vector3d::Zero();
  double thrust_scale = 1.0;
  double thrust_offset_n = 0.0;
  std::optional<double> time_constant_s;
  std::optional<double> yaw_moment_per_thrust_m;
  std::string extra;

  [[nodiscard]] std::string Yaml() const {
    std::ostringstream y;
    y.precision(10);
    y << "description: " << description << "\n"
      << "mass_kg: " << mass_kg << "\n"
      << "inertia_kgm2: [" << inertia_kgm2.x() << ", " << inertia_kgm2.y() << ", " << inertia_kgm2.z() << "]\n"
      << "rotors:\n"
      << "  thrust_scale: " << thrust_scale << "\n"
      << "  thrust_offset_n: " << thrust_offset_n << "\n";
    if (time_constant_s) y << "  time_constant_s: " << *time_constant_s << "\n";
    if (yaw_moment_per_thrust_m) y << "  yaw_moment_per_thrust_m: " << *yaw_moment_per_thrust_m << "\n";
    return y.str() + extra;
  }
};

inline Eigen::Vector3d IdentifiedInertia(const estimation::IdentificationResult& r) {
  using estimation::ParameterId;
  return {r.at(ParameterId::kInertiaX).value, r.at(ParameterId::kInertiaY).value, r.at(ParameterId::kInertiaZ).value};
}

// `scenario_text` with the inline controller model block that ends the file
// replaced by `model: <model_file>`. Fails the test (and throws) when the
// text has no such block.
inline std::string WithModelFile(const std::string& scenario_text, const std::string& model_file) {
  const std::size_t at = scenario_text.rfind("      model:\n");
  if (at == std::string::npos) {
    ADD_FAILURE() << "no inline '      model:' block at the end of the scenario";
    throw std::runtime_error("no model block");
  }
  return scenario_text.substr(0, at) + "      model: " + model_file + "\n";
}

// One segment flown with the nominal belief and with the identified one.
struct SteadyStatePair {
  std::string segment;
  double nominal_px = 0.0;
  double identified_px = 0.0;
  std::int64_t identified_features_lost_steps = 0;
};

// Flies both scenarios (the same mission, one vehicle) and pairs their
// segments' steady-state image errors.
inline std::vector<SteadyStatePair> CompareSteadyState(const server::Scenario& nominal,
                                                       const server::Scenario& identified) {
  const server::RunMetrics a = server::ComputeMetrics(ValueOrFail(server::RunEpisode(nominal)), nominal.metrics);
  const server::RunMetrics b = server::ComputeMetrics(ValueOrFail(server::RunEpisode(identified)), identified.metrics);
  std::vector<SteadyStatePair> out;
  if (a.vehicles.size() != 1u || b.vehicles.size() != 1u ||
      a.vehicles[0].segments.size() != b.vehicles[0].segments.size()) {
    ADD_FAILURE() << "the two scenarios must fly one vehicle through the same segments";
    return out;
  }
  for (std::size_t i = 0; i < a.vehicles[0].segments.size(); ++i) {
    const auto& sa = a.vehicles[0].segments[i];
    const auto& sb = b.vehicles[0].segments[i];
    out.push_back({sa.name, sa.steady_state_px, sb.steady_state_px, sb.features_lost_steps});
  }
  return out;
}

}  // namespace servobench::testing
