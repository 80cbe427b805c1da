// The rendered camera of scenarios/paper_real_rendered.yaml (a ZED-like
// 1280 x 720 camera looking at a 0.3 m ArUco marker), shared by
// render_benchmark.cc and detection_range.cc so that both measure the same
// camera.
#pragma once

#include "servobench/physics/marker_camera.h"

namespace servobench::bench {

inline physics::RenderParams ZedLikeRender() {
  physics::RenderParams r;
  r.marker.size_m = 0.3;
  r.marker.quiet_zone_m = 0.06;
  r.photometric.background_level = 0.35;
  r.photometric.white_level = 0.85;
  r.photometric.electrons_per_ms = 2400;
  r.photometric.gamma = 2.2;
  r.photometric.read_noise_e = 5;
  r.photometric.shot_noise = true;
  r.photometric.vignetting = 0.15;
  return r;
}

}  // namespace servobench::bench
