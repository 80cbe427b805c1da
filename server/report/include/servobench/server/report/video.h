// Camera videos of a finished run (`servobench run --video DIR`), one file
// per vehicle, drawn from the recording after the run:
//
// - a rendered camera (camera.render): each video frame is the last captured
//   frame at or before its time, rendered again from the recorded true state
//   of its capture tick with the run's render seed, so it is the image the
//   detector saw (same pixels: the noise is a function of seed, tick and
//   pixel, physics/marker_camera.h);
// - a point camera: a synthetic view, the target's projected points (true
//   pixels) joined as a dark quadrilateral on grey.
//
// Overlay: detected corners (green rings; rendered cameras), the true
// projected points (small blue dots; point cameras), the desired features of
// the segment (red crosses), the error vectors from each feature to its goal
// (yellow), and a text line: time, segment, status (detected / NOT DETECTED,
// the controller's mode, crashed / diverged).
//
// Files: `<dir>/<vehicle>.mp4` (OpenCV VideoWriter, FFmpeg backend, MPEG-4
// Part 2 'mp4v') when the FFmpeg backend opens it, else `<dir>/<vehicle>.avi`
// (Motion JPEG). Each is written to `<vehicle>.partial.<ext>` and renamed
// when complete, so a failure leaves no half-written video. Memory is one
// frame per vehicle (frames are encoded as they are drawn).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "servobench/common/result.h"
#include "servobench/physics/marker_camera.h"
#include "servobench/physics/target.h"
#include "servobench/server/engine/recording.h"
#include "servobench/server/scenario/scenario.h"

namespace servobench::server {

struct VideoOptions {
  double rate_hz = 25.0;  // video frames per simulated second (the file plays in real time), (0, 1000]
  double scale = 1.0;     // image size relative to the camera's, (0, 1]
};

// Before the run: the options are in range and `dir` can be created and
// written (a probe file is created and removed). Errors name --video,
// --video-rate or --video-scale and the accepted range.
[[nodiscard]] Status CheckVideoOutput(const VideoOptions& options, const std::filesystem::path& dir);

struct VideoFile {
  std::string vehicle;
  std::filesystem::path path;
  std::string codec;  // "mp4v (MP4, FFmpeg)" or "MJPG (AVI)"
  int frames = 0;
  int width_px = 0;
  int height_px = 0;
};

// progress(frames written, frames in all videos), called every few frames.
using VideoProgress = std::function<void(std::int64_t, std::int64_t)>;

// One video per vehicle of `recording`, which `scenario` produced (vehicles
// in the same order). Creates dir.
[[nodiscard]] Result<std::vector<VideoFile>> WriteVideos(const EpisodeRecording& recording, const Scenario& scenario,
                                                         const VideoOptions& options, const std::filesystem::path& dir,
                                                         const VideoProgress& progress = {});

// The image of one recorded frame of a rendered camera, full frame, as the
// run captured it: `renderer` built from the vehicle's camera and render
// section, `render_seed` = VehicleSeed(run seed, vehicle name, 2).
[[nodiscard]] physics::GrayImage ReplayRenderedFrame(const physics::MarkerRenderer& renderer,
                                                     const physics::Target& target, const VehicleRecording& vehicle,
                                                     std::uint64_t render_seed, const RenderedFrameRecord& frame);

}  // namespace servobench::server
