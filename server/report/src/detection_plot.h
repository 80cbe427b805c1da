// Internal to report/: the detection chart of a rendered camera
// (recording.h RenderedFrameRecord), drawn into the vehicle's plot script.
#pragma once

#include <filesystem>
#include <string>

#include "servobench/server/engine/recording.h"

namespace servobench::server::internal {

// Appends to the gnuplot script `s` a 2 x 2 chart in `png`: detection rate
// and corner RMS error against the distance to the marker (top) and the
// viewing angle (bottom), each frame binned into 20 equal bins over the
// range the run covered; corner error per detected frame as dots, the
// bin's RMS as a line.
void DetectionPlot(std::string& s, const VehicleRecording& v, const std::filesystem::path& png);

}  // namespace servobench::server::internal
