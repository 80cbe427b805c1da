// Detection range of the rendered camera (physics/marker_camera.h): the
// detection rate and corner error of a 0.3 m ArUco 4x4 marker seen by the
// ZED-like camera of scenarios/paper_real_rendered.yaml (no motion), against
// distance (fronto-parallel) and viewing angle (at 2 m). Prints the table of
// docs/rendered_camera.md ("Detection range"); not a timing benchmark.
//   ./detection_range [frames per point, default 20]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "servobench/physics/attitude.h"
#include "servobench/physics/camera.h"
#include "servobench/physics/marker_camera.h"
#include "servobench/physics/target.h"
#include "zed_like_render.h"

namespace {

using namespace servobench::physics;

struct Point {
  double rate = 0.0;
  double rms_px = NAN;
};

// The vehicle on a horizontal circle of radius distance_m around the marker, angle_deg off its normal, yawed to face it.
Point Measure(const MarkerRenderer& renderer, double distance_m, double angle_deg, int frames) {
  const Eigen::Vector3d p_WT(0.0, 0.0, 1.5);
  const Target target = MakeSquareTarget(0.3, p_WT, FacingOrientation({1, 0, 0}));
  const double a = angle_deg * M_PI / 180.0;
  VehicleState truth;
  truth.p_W_m = p_WT - distance_m * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0) + Eigen::Vector3d(0, 0.013, -0.007);
  truth.q_WB = QuaternionFromEulerZyx({0.0, 0.0, a});
  const CameraModel model(renderer.camera());
  std::vector<Eigen::Vector3d> points_C;
  for (const auto& p_W : target.PointsW()) points_C.push_back(model.PointInCamera(truth, p_W));
  const std::vector<Eigen::Vector2d> px = ProjectPoints(renderer.camera().intrinsics, points_C);
  int detected = 0;
  double sum_sq = 0.0;
  for (int f = 0; f < frames; ++f) {
    const Detection d = renderer.Capture(truth, target, 7, static_cast<std::uint64_t>(f));
    if (!d.detected) continue;
    ++detected;
    for (std::size_t i = 0; i < 4; ++i) sum_sq += (d.corners_px[i] - px[i]).squaredNorm();
  }
  Point p;
  p.rate = static_cast<double>(detected) / frames;
  if (detected > 0) p.rms_px = std::sqrt(sum_sq / (4.0 * detected));
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 20;
  const MarkerRenderer renderer(CameraParams{}, servobench::bench::ZedLikeRender());
  std::printf("| distance (m), fronto | marker (px) | detection rate | corner RMS (px) |\n|---|---|---|---|\n");
  for (const double d : {1.0, 1.3, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 20.0}) {
    const Point p = Measure(renderer, d, 0.0, frames);
    std::printf("| %.1f | %.0f | %.2f | %.3f |\n", d, 700.0 * 0.3 / d, p.rate, p.rms_px);
  }
  std::printf("\n| angle (deg) at 2 m | detection rate | corner RMS (px) |\n|---|---|---|\n");
  for (const double a : {0.0, 15.0, 30.0, 45.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0}) {
    const Point p = Measure(renderer, 2.0, a, frames);
    std::printf("| %.0f | %.2f | %.3f |\n", a, p.rate, p.rms_px);
  }
  return 0;
}
