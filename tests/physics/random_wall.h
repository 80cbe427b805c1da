// A cluttered wall texture for the rendered-camera tests: width x height
// random grey texels from a fixed linear congruential generator, so every
// run (and every machine) sees the same wall.
#pragma once

#include <cstdint>
#include <memory>

#include "servobench/physics/marker_camera.h"

namespace servobench::physics {

inline std::shared_ptr<const WallImage> RandomWall(int width, int height, std::uint32_t seed) {
  auto image = std::make_shared<WallImage>();
  image->width = width;
  image->height = height;
  std::uint32_t state = seed;
  for (int i = 0; i < width * height; ++i) {
    state = state * 1664525u + 1013904223u;
    image->reflectance.push_back(static_cast<float>(state >> 24) / 255.0f);
  }
  return image;
}

}  // namespace servobench::physics
