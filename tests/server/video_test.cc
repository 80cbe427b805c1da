// --video (server/report/video.h): the videos have one frame per 1/rate of
// simulated time at the scaled size (read back with cv::VideoCapture), a
// rendered camera's video frames are the images the detector saw (the
// replayed image gives the recorded detection exactly), and a directory that
// cannot be created is an error before anything is written.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "servobench/physics/marker_camera.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/report/video.h"
#include "servobench/server/scenario/scenario.h"
#include "result_value.h"

namespace servobench::server {
namespace {

namespace fs = std::filesystem;

// Two kinematic cameras on one marker: `rendered` (camera.render, shot and
// read noise, 4-sample motion blur) and `points` (the point camera), 1.5 s.
constexpr const char* kScenario = R"(name: video
seed: 7
world: {physics_rate_hz: 1000, control_rate_hz: 100}
targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}
vehicles:
  - name: rendered
    model: kinematic
    initial: {goal: {distance_m: 1.6, left_m: 0.1, up_m: 0.05, yaw_deg: 4}}
    camera:
      pixel_noise_px: 0
      render: {exposure_ms: 5, blur_samples: 4, shot_noise: true, read_noise_e: 3, gamma: 2.2}
    controller: {ibvs: {gain: 1.0, depth: desired}}
    mission:
      - {name: converge, duration_s: 1.5, goal: {distance_m: 1.3}}
  - name: points
    model: kinematic
    initial: {goal: {distance_m: 1.6, left_m: -0.1}}
    camera: {pixel_noise_px: 0}
    controller: {ibvs: {gain: 1.0, depth: desired}}
    mission:
      - {name: converge, duration_s: 1.5, goal: {distance_m: 1.3}}
)";

struct Flown {
  Scenario scenario;
  EpisodeRecording recording;
};

// Flown once for all tests of this file.
const Flown& Fly() {
  static const Flown run = [] {
    ScenarioLoad load = ParseScenario(kScenario, {});
    EXPECT_TRUE(load.scenario.has_value()) << load.error;
    Flown r{*load.scenario, {}};
    r.recording = servobench::testing::ValueOrFail(RunEpisode(r.scenario, {}));
    return r;
  }();
  return run;
}

fs::path TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("servobench_video_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  return dir;
}

TEST(VideoTest, WritesOneVideoPerVehicleThatReadsBackWithTheRightFramesAndSize) {
  const Flown& run = Fly();
  const fs::path dir = TempDir("write");
  const VideoOptions options{10.0, 0.5};
  const auto files = WriteVideos(run.recording, run.scenario, options, dir);
  ASSERT_TRUE(files.ok()) << files.error().message;
  ASSERT_EQ(files->size(), 2u);
  // Frames at t = 0, 0.1, ..., up to the last tick (1.49 s): 15.
  const int expected_frames = static_cast<int>(std::floor(run.recording.vehicles[0].ticks.back().t_s * 10.0 + 1e-9)) + 1;
  EXPECT_EQ(expected_frames, 15);
  for (const VideoFile& f : *files) {
    SCOPED_TRACE(f.path.string());
    EXPECT_TRUE(fs::exists(f.path));
    EXPECT_EQ(f.frames, expected_frames);
    cv::VideoCapture in(f.path.string());
    ASSERT_TRUE(in.isOpened());
    int read = 0;
    cv::Mat frame;
    while (in.read(frame)) {
      EXPECT_EQ(frame.cols, 640);
      EXPECT_EQ(frame.rows, 360);
      ++read;
    }
    EXPECT_EQ(read, expected_frames);
  }
  // Only the finished videos are left (no partial files, no probe).
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 2);
  fs::remove_all(dir);
}

TEST(VideoTest, ReplayedFramesAreTheImagesTheDetectorSaw) {
  const Flown& run = Fly();
  const VehicleRecording& v = run.recording.vehicles[0];
  ASSERT_TRUE(v.rendered);
  ASSERT_GT(v.rendered_frames.size(), 100u);
  const VehicleSpec& spec = run.scenario.vehicles[0];
  const physics::MarkerRenderer renderer(spec.camera, *spec.render);
  const physics::Target& target = run.scenario.targets[0].target;
  const std::uint64_t seed = VehicleSeed(run.recording.seed, v.name, 2);
  int checked = 0;
  for (std::size_t i = 0; i < v.rendered_frames.size(); i += 17) {
    const RenderedFrameRecord& f = v.rendered_frames[i];
    const physics::GrayImage image = ReplayRenderedFrame(renderer, target, v, seed, f);
    ASSERT_EQ(image.width, 1280);
    const auto corners = renderer.Detect(image);
    ASSERT_EQ(corners.has_value(), f.detected) << "frame " << i;
    if (!corners) continue;
    // The run searched its ROI, the replay the full frame: the same pixels
    // (tests/physics/marker_raster_test.cc, RoiPixelsEqualTheFullFrame), but
    // cv::aruco refines corners in float coordinates of the searched crop and
    // cv::cornerSubPix stops on a step threshold, so another crop can stop a
    // few thousandths of a pixel elsewhere (measured: 0.002 px on one frame).
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(((*corners)[c] - f.corners_px[c]).norm(), 0.0, 0.01) << "frame " << i;
    ++checked;
  }
  EXPECT_GT(checked, 5);
}

TEST(VideoTest, BadOutputIsAnErrorBeforeAnythingIsWritten) {
  const fs::path dir = TempDir("bad");
  fs::create_directories(dir);
  const fs::path file = dir / "a_file";
  std::ofstream(file) << "x";
  const Status under_file = CheckVideoOutput({}, file / "videos");
  ASSERT_FALSE(under_file.ok());
  EXPECT_NE(under_file.error().message.find("--video: cannot create directory '" + (file / "videos").string() + "'"),
            std::string::npos)
      << under_file.error().message;
  const Status rate = CheckVideoOutput({0.0, 1.0}, dir);
  ASSERT_FALSE(rate.ok());
  EXPECT_EQ(rate.error().message.rfind("--video-rate: must be in (0, 1000]", 0), 0u) << rate.error().message;
  const Status scale = CheckVideoOutput({25.0, 1.5}, dir);
  ASSERT_FALSE(scale.ok());
  EXPECT_EQ(scale.error().message.rfind("--video-scale: must be in (0, 1]", 0), 0u) << scale.error().message;
  // WriteVideos checks first: nothing is written into a bad directory.
  const Flown& run = Fly();
  const auto files = WriteVideos(run.recording, run.scenario, {0.0, 1.0}, dir / "out");
  EXPECT_FALSE(files.ok());
  EXPECT_FALSE(fs::exists(dir / "out"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace servobench::server
