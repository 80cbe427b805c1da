// camera.render end to end: the reader's errors name the field and the
// range, and a rendered camera flies the same loop as the point camera:
// without noise both converge to the same image, an undetected marker is
// lost features, and detection metrics come out per vehicle and segment.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/scenario/scenario.h"
#include "result_value.h"

namespace servobench::server {
namespace {

// A kinematic camera (the IBVS law alone, no quadrotor) servoing onto a
// square target; `render` is the camera's render section (empty: point camera).
std::string Kinematic(const std::string& render, const std::string& target_extra = "",
                      const std::string& camera_extra = "", double duration_s = 12.0) {
  return "name: rendered\n"
         "world: {physics_rate_hz: 1000, control_rate_hz: 100}\n"
         "targets:\n"
         "  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180" +
         target_extra +
         "}\n"
         "vehicles:\n"
         "  - name: cam\n"
         "    model: kinematic\n"
         "    initial: {goal: {distance_m: 1.45, left_m: 0.08, up_m: 0.05, yaw_deg: 3}}\n"
         "    camera:\n"
         "      pixel_noise_px: 0\n" +
         camera_extra + (render.empty() ? std::string() : "      render: " + render + "\n") +
         "    controller: {ibvs: {gain: 1.0, depth: desired}}\n"
         "    mission:\n"
         "      - {name: converge, duration_s: " +
         std::to_string(duration_s) + ", goal: {distance_m: 1.3}}\n";
}

std::string LoadError(const std::string& yaml) {
  const ScenarioLoad load = ParseScenario(yaml, {});
  EXPECT_FALSE(load.scenario.has_value()) << yaml;
  return load.error;
}

Scenario LoadOk(const std::string& yaml) {
  ScenarioLoad load = ParseScenario(yaml, {});
  EXPECT_TRUE(load.scenario.has_value()) << load.error;
  return load.scenario ? *load.scenario : Scenario{};
}

TEST(RenderedCameraTest, BadRenderSectionsNameTheFieldAndRange) {
  // A mistake in the marker or the sensor must not fly a default instead.
  const std::string base = "vehicles[0].camera.render.";
  EXPECT_EQ(LoadError(Kinematic("{marker: {family: aruco_5x5_100}}")),
            base + "marker.family: unknown value 'aruco_5x5_100'; accepted: aruco_4x4_50, aruco_6x6_250, apriltag_36h11");
  EXPECT_EQ(LoadError(Kinematic("{marker: {id: 50}}")),
            base + "marker.id: must be in [0, 49] for aruco_4x4_50, got 50");
  EXPECT_EQ(LoadError(Kinematic("{marker: {size_m: 0.4}}")),
            base + "marker.size_m: must equal the target's side_m (0.3): the marker's outer corners are the "
                   "target's four points, got 0.4");
  EXPECT_EQ(LoadError(Kinematic("{exposure_ms: 0}")), base + "exposure_ms: must be > 0, got 0");
  EXPECT_EQ(LoadError(Kinematic("{exposure_ms: -2}")), base + "exposure_ms: must be > 0, got -2");
  EXPECT_EQ(LoadError(Kinematic("{supersampling: 0}")), base + "supersampling: must be in [1, 256], got 0");
  EXPECT_EQ(LoadError(Kinematic("{detector: {corner_refinement_win_size: 0}}")),
            base + "detector.corner_refinement_win_size: must be in [1, 32], got 0");
  EXPECT_EQ(LoadError(Kinematic("{colour: red}")).rfind(base + "colour: unknown key; accepted: marker", 0), 0u);
  std::string noisy = Kinematic("{}");
  noisy.replace(noisy.find("pixel_noise_px: 0"), 17, "pixel_noise_px: 0.3");
  EXPECT_EQ(LoadError(noisy), "vehicles[0].camera.pixel_noise_px: must be 0 with a rendered camera (the image carries "
                              "its own sensor noise), got 0.3");
}

TEST(RenderedCameraTest, PointAndRenderedConvergeToTheSameImage) {
  // Noise-free, no blur: the rendered loop sees the detector's corners, the
  // point loop the projection; both must end at the goal image within
  // 0.2 px (true pixels), the detector's corner bias included.
  const Scenario point = LoadOk(Kinematic(""));
  const Scenario rendered = LoadOk(Kinematic("{blur_samples: 1, shot_noise: false, read_noise_e: 0}"));
  ASSERT_TRUE(rendered.vehicles[0].render.has_value());
  const RunMetrics mp = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(point, {})), point.metrics);
  const RunMetrics mr = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(rendered, {})), rendered.metrics);
  const double fp = mp.vehicles[0].segments[0].final_feature_rms_px;
  const double fr = mr.vehicles[0].segments[0].final_feature_rms_px;
  EXPECT_LT(fp, 0.05);
  EXPECT_LT(std::abs(fr - fp), 0.2) << "point " << fp << " px, rendered " << fr << " px";
  ASSERT_TRUE(mr.vehicles[0].detection.has_value());
  EXPECT_EQ(mr.vehicles[0].detection->detection_rate, 1.0);
  EXPECT_LT(mr.vehicles[0].detection->corner_p95_px, 0.3);
  EXPECT_FALSE(mp.vehicles[0].detection.has_value());
}

TEST(RenderedCameraTest, AnUndetectedMarkerIsLostFeatures) {
  // A marker the detector cannot decode (here: ink as light as the paper)
  // must be lost, exactly as a target out of view.
  const Scenario s =
      LoadOk(Kinematic("{black_level: 0.9, shot_noise: false, read_noise_e: 0}", "", "", 0.5));
  const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s, {}));
  const RunMetrics m = ComputeMetrics(rec, s.metrics);
  ASSERT_TRUE(m.vehicles[0].detection.has_value());
  EXPECT_EQ(m.vehicles[0].detection->detected, 0);
  EXPECT_EQ(m.vehicles[0].detection->frames, m.vehicles[0].detection->frames_lost);
  EXPECT_EQ(m.vehicles[0].features_lost_steps, static_cast<std::int64_t>(rec.vehicles[0].ticks.size()));
}

}  // namespace
}  // namespace servobench::server
