// Internal to engine/: one capture of a rendered camera in the episode loop.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "servobench/physics/camera.h"
#include "servobench/physics/marker_camera.h"
#include "servobench/physics/target.h"
#include "servobench/server/engine/recording.h"

namespace servobench::server {

// Renders and detects the marker at capture tick k (physics/marker_camera.h)
// and writes the observation the sensor delivers into `out`: the detected
// corners as pixels with the true corner depths (the stereo noise is the
// sensor's), or all four kNotDetected. `truth_obs` is the noise-free
// projection of the same tick (the corner-error reference). Returns the
// frame's record: detection, corner errors, distance, viewing angle, times.
[[nodiscard]] RenderedFrameRecord CaptureRenderedFrame(const physics::MarkerRenderer& renderer,
                                                       const physics::CameraModel& model, const physics::Target& target,
                                                       std::span<const Eigen::Vector3d> points_W,
                                                       const physics::VehicleState& truth,
                                                       std::span<const physics::FeatureObservation> truth_obs,
                                                       std::uint64_t seed, std::int64_t k, int segment,
                                                       std::vector<physics::FeatureObservation>& out);

}  // namespace servobench::server
