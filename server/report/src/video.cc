#include "servobench/server/report/video.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <system_error>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "servobench/server/engine/episode.h"
#include "servobench/server/report/outputs.h"

namespace servobench::server {
namespace {

namespace fs = std::filesystem;
namespace phy = servobench::physics;

const cv::Scalar kGreen(60, 220, 60);
const cv::Scalar kRed(40, 40, 230);
const cv::Scalar kYellow(0, 215, 255);
const cv::Scalar kBlue(230, 120, 40);

// The container and codec this machine's OpenCV can write: MP4 through the
// FFmpeg backend when it opens, else Motion JPEG in AVI (always built in).
struct Container {
  std::string extension;
  int fourcc = 0;
  int api = cv::CAP_ANY;
  std::string name;
};

std::optional<cv::VideoWriter> OpenWriter(const fs::path& partial, const Container& c, double fps, cv::Size size) {
  cv::VideoWriter w;
  if (!w.open(partial.string(), c.api, c.fourcc, fps, size, true)) return std::nullopt;
  return w;
}

std::vector<Container> Containers() {
  return {{".mp4", cv::VideoWriter::fourcc('m', 'p', '4', 'v'), cv::CAP_FFMPEG, "mp4v (MP4, FFmpeg)"},
          {".avi", cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), cv::CAP_OPENCV_MJPEG, "MJPG (AVI)"}};
}

bool Finite(const Eigen::Vector2d& p) { return std::isfinite(p.x()) && std::isfinite(p.y()); }

cv::Point Px(const Eigen::Vector2d& p, double scale) {
  return {static_cast<int>(std::lround(p.x() * scale)), static_cast<int>(std::lround(p.y() * scale))};
}

std::string ModeText(const VehicleRecording& v, const TickRecord& row) {
  const double t = row.t_s;
  if (v.crashed && t >= v.crash_time_s) return "CRASHED";
  if (v.diverged && t >= v.diverge_time_s) return "DIVERGED";
  if (v.numerical_error && t >= v.numerical_error_time_s) return "NUMERICAL ERROR";
  if (!v.controller_fault.empty() && t >= v.controller_fault_time_s) return v.controller_fault;
  if (row.features_lost) return "features lost";
  if (row.fallback) return "fallback";
  return v.controller;
}

// One vehicle's video: which recorded tick and rendered frame each video frame shows.
class VehicleVideo {
 public:
  VehicleVideo(const EpisodeRecording& run, const VehicleRecording& v, const VehicleSpec& spec,
               const phy::Target& target, const VideoOptions& options)
      : run_(run), v_(v), target_(target), options_(options) {
    if (v.rendered && spec.render) {
      renderer_ = std::make_unique<phy::MarkerRenderer>(spec.camera, *spec.render);
      render_seed_ = VehicleSeed(run.seed, v.name, 2);
    }
    size_ = cv::Size(std::max(1, static_cast<int>(std::lround(v.image_width_px * options.scale))),
                     std::max(1, static_cast<int>(std::lround(v.image_height_px * options.scale))));
  }

  [[nodiscard]] std::int64_t FrameCount() const {
    if (v_.ticks.empty()) return 0;
    return static_cast<std::int64_t>(std::floor(v_.ticks.back().t_s * options_.rate_hz + 1e-9)) + 1;
  }
  [[nodiscard]] cv::Size size() const { return size_; }

  // Video frame i (time i / rate), BGR at the output size.
  cv::Mat Frame(std::int64_t i) {
    const double t = static_cast<double>(i) / options_.rate_hz;
    const auto k = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(t / run_.control_period_s + 1e-9)), 0,
                                            static_cast<std::int64_t>(v_.ticks.size()) - 1);
    const TickRecord& row = v_.ticks[static_cast<std::size_t>(k)];
    const RenderedFrameRecord* frame = LatestFrame(k);
    cv::Mat image = renderer_ ? RenderedBackground(frame) : SyntheticBackground(k);
    DrawOverlay(image, row, k, frame);
    return image;
  }

 private:
  const RenderedFrameRecord* LatestFrame(std::int64_t k) {
    if (!renderer_) return nullptr;
    while (next_frame_ < v_.rendered_frames.size() && v_.rendered_frames[next_frame_].tick <= k) ++next_frame_;
    return next_frame_ == 0 ? nullptr : &v_.rendered_frames[next_frame_ - 1];
  }

  // The captured image (grey, as the detector saw it), kept while later video frames show the same capture.
  cv::Mat RenderedBackground(const RenderedFrameRecord* frame) {
    if (frame == nullptr) return cv::Mat(size_, CV_8UC3, cv::Scalar::all(0));
    if (frame != cached_frame_) {
      const phy::GrayImage g = ReplayRenderedFrame(*renderer_, target_, v_, render_seed_, *frame);
      const cv::Mat grey(g.height, g.width, CV_8UC1, const_cast<std::uint8_t*>(g.pixels.data()));
      cv::Mat scaled;
      if (size_ == grey.size()) {
        scaled = grey.clone();
      } else {
        cv::resize(grey, scaled, size_, 0, 0, cv::INTER_AREA);
      }
      cv::cvtColor(scaled, cached_image_, cv::COLOR_GRAY2BGR);
      cached_frame_ = frame;
    }
    return cached_image_.clone();
  }

  // Point camera: the projected points as a dark quadrilateral (polygon) on grey.
  cv::Mat SyntheticBackground(std::int64_t k) const {
    cv::Mat image(size_, CV_8UC3, cv::Scalar::all(128));
    std::vector<cv::Point> poly;
    for (int p = 0; p < v_.num_points; ++p) {
      const Eigen::Vector2d& px = v_.pixel(k, p);
      if (Finite(px)) poly.push_back(Px(px, options_.scale));
    }
    if (poly.size() >= 3) cv::fillPoly(image, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar::all(40), cv::LINE_AA);
    return image;
  }

  void DrawOverlay(cv::Mat& image, const TickRecord& row, std::int64_t k, const RenderedFrameRecord* frame) const {
    const double s = options_.scale;
    const SegmentRecord* seg =
        row.segment >= 0 && row.segment < static_cast<int>(v_.segments.size()) ? &v_.segments[static_cast<std::size_t>(row.segment)] : nullptr;
    const int r = std::max(2, static_cast<int>(std::lround(6 * s)));
    for (int p = 0; p < v_.num_points; ++p) {
      Eigen::Vector2d feature = v_.pixel(k, p);
      if (renderer_) feature = frame != nullptr && frame->detected ? frame->corners_px[static_cast<std::size_t>(p)]
                                                                   : Eigen::Vector2d(NAN, NAN);
      const bool has_goal = seg != nullptr && static_cast<std::size_t>(p) < seg->goal_px.size() &&
                            Finite(seg->goal_px[static_cast<std::size_t>(p)]);
      if (has_goal) {
        cv::drawMarker(image, Px(seg->goal_px[static_cast<std::size_t>(p)], s), kRed, cv::MARKER_CROSS, 2 * r + 4, 2,
                       cv::LINE_AA);
      }
      if (!Finite(feature)) continue;
      if (has_goal) cv::line(image, Px(feature, s), Px(seg->goal_px[static_cast<std::size_t>(p)], s), kYellow, 1, cv::LINE_AA);
      if (renderer_) {
        cv::circle(image, Px(feature, s), r, kGreen, 2, cv::LINE_AA);
      } else {
        cv::circle(image, Px(feature, s), std::max(2, r / 2), kBlue, cv::FILLED, cv::LINE_AA);
      }
    }
    char text[256];
    const std::string detection = !renderer_ ? "" : frame != nullptr && frame->detected ? "  detected" : "  NOT DETECTED";
    std::snprintf(text, sizeof text, "%s  t %.2f s  %s%s  %s  err %.1f px", v_.name.c_str(), row.t_s,
                  seg != nullptr ? seg->name.c_str() : "-", detection.c_str(), ModeText(v_, row).c_str(),
                  row.feature_rms_px);
    const double font = std::max(0.35, 0.6 * s);
    const int baseline_y = std::max(12, static_cast<int>(std::lround(24 * s)));
    cv::putText(image, text, {8, baseline_y}, cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar::all(0), 3, cv::LINE_AA);
    cv::putText(image, text, {8, baseline_y}, cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar::all(255), 1, cv::LINE_AA);
  }

  const EpisodeRecording& run_;
  const VehicleRecording& v_;
  const phy::Target& target_;
  VideoOptions options_;
  std::unique_ptr<phy::MarkerRenderer> renderer_;
  std::uint64_t render_seed_ = 0;
  cv::Size size_;
  std::size_t next_frame_ = 0;
  const RenderedFrameRecord* cached_frame_ = nullptr;
  cv::Mat cached_image_;
};

// Writes one vehicle's video to a partial file, renames it when complete.
Result<VideoFile> WriteVehicleVideo(VehicleVideo& video, const std::string& vehicle, const fs::path& dir,
                                    double rate_hz, std::int64_t& done, std::int64_t total,
                                    const VideoProgress& progress) {
  const std::string stem = FileSafeName(vehicle);
  for (const Container& c : Containers()) {
    const fs::path partial = dir / (stem + ".partial" + c.extension);
    std::optional<cv::VideoWriter> writer = OpenWriter(partial, c, rate_hz, video.size());
    if (!writer) continue;
    VideoFile file{vehicle, dir / (stem + c.extension), c.name, 0, video.size().width, video.size().height};
    for (std::int64_t i = 0; i < video.FrameCount(); ++i) {
      writer->write(video.Frame(i));
      ++file.frames;
      ++done;
      if (progress && (done % 25 == 0 || done == total)) progress(done, total);
    }
    writer->release();
    std::error_code ec;
    fs::rename(partial, file.path, ec);
    if (ec) {
      fs::remove(partial, ec);
      return Error("--video: cannot write '" + file.path.string() + "'");
    }
    return file;
  }
  return Error("--video: OpenCV cannot open a video writer (neither FFmpeg MP4 nor MJPG AVI) in '" + dir.string() + "'");
}

}  // namespace

Status CheckVideoOutput(const VideoOptions& options, const fs::path& dir) {
  if (!(options.rate_hz > 0.0 && options.rate_hz <= 1000.0)) {
    return Error("--video-rate: must be in (0, 1000] frames per simulated second, got " + std::to_string(options.rate_hz));
  }
  if (!(options.scale > 0.0 && options.scale <= 1.0)) {
    return Error("--video-scale: must be in (0, 1], got " + std::to_string(options.scale));
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    return Error("--video: cannot create directory '" + dir.string() + "'" + (ec ? ": " + ec.message() : ""));
  }
  const fs::path probe = dir / ".servobench_video_probe";
  {
    std::ofstream out(probe);
    out << "probe\n";
    if (!out) return Error("--video: directory '" + dir.string() + "' is not writable");
  }
  fs::remove(probe, ec);
  return {};
}

phy::GrayImage ReplayRenderedFrame(const phy::MarkerRenderer& renderer, const phy::Target& target,
                                   const VehicleRecording& vehicle, std::uint64_t render_seed,
                                   const RenderedFrameRecord& frame) {
  // The capture at tick k used the true state at the start of tick k: row k's state.
  const TickRecord& row = vehicle.ticks.at(static_cast<std::size_t>(frame.tick));
  phy::VehicleState truth;
  truth.p_W_m = row.p_W_m;
  truth.v_W_mps = row.v_W_mps;
  truth.q_WB = row.q_WB;
  truth.omega_B_radps = row.omega_B_radps;
  const std::vector<phy::TargetInCamera> poses = renderer.ExposurePoses(truth, target);
  const phy::CameraIntrinsics& in = renderer.camera().intrinsics;
  return renderer.Render(poses, {0, 0, in.width_px, in.height_px}, render_seed, static_cast<std::uint64_t>(frame.tick));
}

Result<std::vector<VideoFile>> WriteVideos(const EpisodeRecording& recording, const Scenario& scenario,
                                           const VideoOptions& options, const fs::path& dir,
                                           const VideoProgress& progress) {
  if (Status ok = CheckVideoOutput(options, dir); !ok) return ok.error();
  if (recording.vehicles.size() != scenario.vehicles.size()) {
    return Error("--video: the recording has " + std::to_string(recording.vehicles.size()) +
                 " vehicles, the scenario " + std::to_string(scenario.vehicles.size()));
  }
  std::vector<std::unique_ptr<VehicleVideo>> videos;
  std::int64_t total = 0;
  for (std::size_t i = 0; i < recording.vehicles.size(); ++i) {
    const VehicleSpec& spec = scenario.vehicles[i];
    const phy::Target& target = scenario.targets.at(static_cast<std::size_t>(spec.target_index)).target;
    videos.push_back(std::make_unique<VehicleVideo>(recording, recording.vehicles[i], spec, target, options));
    total += videos.back()->FrameCount();
  }
  std::vector<VideoFile> files;
  std::int64_t done = 0;
  for (std::size_t i = 0; i < videos.size(); ++i) {
    Result<VideoFile> file =
        WriteVehicleVideo(*videos[i], recording.vehicles[i].name, dir, options.rate_hz, done, total, progress);
    if (!file) return file.error();
    files.push_back(std::move(*file));
  }
  return files;
}

}  // namespace servobench::server
