// Rendered camera cost per frame (physics/marker_camera.h): render and
// detect a 0.3 m ArUco marker at 1.3 m in a 1280 x 720 ZED-like image, with
// the ROI (the default) and with the full frame, with and without motion
// blur. Counters: frames_per_s, and realtime_x = frames_per_s / 100 (a
// 100 Hz camera; the loop's other work is not included).
// Run pinned to one core on an idle machine:  taskset -c 0 ./render_benchmark
#include <cmath>

#include <benchmark/benchmark.h>

#include "servobench/physics/attitude.h"
#include "servobench/physics/marker_camera.h"
#include "zed_like_render.h"
#include "servobench/physics/target.h"

namespace {

using namespace servobench::physics;

// window_px 0: the default adaptive-threshold window (one of 13 px);
// otherwise that one window (detector.adaptive_thresh_win_size_min = max).
// variant 1: detector.use_aruco3_detection, min_side_length_canonical_img 32,
// min_marker_length_ratio_original_img 0.2 (with the default ratio 0 the
// image is not downscaled and nothing is saved; a full-frame search, /0/...,
// runs without it, see MarkerRenderer::Detect);
// variant 2: roi_margin_px 4 instead of 24 (a smaller search and render region);
// variant 3: OpenCV's three windows (3, 13, 23 px), the default before 2026-12-18.
RenderParams ZedLike(bool roi, int blur_samples, int window_px, int variant) {
  RenderParams r = servobench::bench::ZedLikeRender();
  r.blur_samples = blur_samples;
  r.roi = roi;
  if (variant == 1) {
    r.detector.use_aruco3_detection = true;
    r.detector.min_marker_length_ratio_original_img = 0.2;
  }
  if (variant == 2) r.roi_margin_px = 4;
  if (variant == 3) {
    r.detector.adaptive_thresh_win_size_min = 3;
    r.detector.adaptive_thresh_win_size_max = 23;
  }
  if (window_px > 0) {
    r.detector.adaptive_thresh_win_size_min = window_px;
    r.detector.adaptive_thresh_win_size_max = window_px;
  }
  return r;
}

void BM_RenderAndDetect(benchmark::State& state) {
  const bool roi = state.range(0) != 0;
  const int blur = static_cast<int>(state.range(1));
  const CameraParams camera;
  const int window = static_cast<int>(state.range(2));
  const MarkerRenderer renderer(camera, ZedLike(roi, blur, window, static_cast<int>(state.range(3))));
  const Target target = MakeSquareTarget(0.3, {1.3, 0.0, 1.5}, FacingOrientation({1, 0, 0}));
  VehicleState truth;
  truth.p_W_m = {0.0, 0.05, 1.47};
  truth.v_W_mps = {0.1, 0.05, 0.0};
  truth.omega_B_radps = {0.05, 0.1, 0.2};
  std::uint64_t frame = 0;
  double render_us = 0.0;
  double detect_us = 0.0;
  std::int64_t detected = 0;
  for (auto _ : state) {
    const Detection d = renderer.Capture(truth, target, 1, frame++);
    render_us += d.render_us;
    detect_us += d.detect_us;
    detected += d.detected ? 1 : 0;
    benchmark::DoNotOptimize(d.corners_px);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["frames_per_s"] = benchmark::Counter(n, benchmark::Counter::kIsRate);
  state.counters["realtime_x"] = benchmark::Counter(n / 100.0, benchmark::Counter::kIsRate);
  state.counters["render_us"] = render_us / n;
  state.counters["detect_us"] = detect_us / n;
  state.counters["detection_rate"] = static_cast<double>(detected) / n;
}
// Args: {roi, blur_samples, threshold window (0: the default), variant (above)}.
BENCHMARK(BM_RenderAndDetect)
    ->Args({1, 1, 0, 0})
    ->Args({1, 4, 0, 0})
    ->Args({0, 1, 0, 0})
    ->Args({0, 4, 0, 0})
    ->Args({1, 1, 0, 3})
    ->Args({1, 1, 23, 0})
    ->Args({1, 1, 0, 1})
    ->Args({1, 1, 0, 2})
    ->Args({0, 1, 0, 1})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
