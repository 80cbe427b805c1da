// The rendered camera's textured wall (marker_camera.h: WallImage,
// WallTexture): reading the image and checking the texture's size.
#include <dlfcn.h>

#include <cmath>
#include <filesystem>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "servobench/physics/marker_camera.h"

namespace servobench::physics {
namespace {

// 4096 x 4096 texels (64 MB of floats): far more than a camera can resolve on a wall.
constexpr long long kMaxTexels = 4096LL * 4096LL;

// cv::imread, from OpenCV's imgcodecs opened on first use rather than linked.
// Debian's imgcodecs needs about 115 more shared libraries (GDAL, Poppler,
// HDF5, ...), whose loading costs every process that links it about 0.1 CPU s
// at start-up (0.3 s under AddressSanitizer), while only a scenario with a
// textured wall decodes an image. SERVOBENCH_IMGCODECS_SONAME comes from
// physics/CMakeLists.txt. kImreadSymbol is the (Itanium C++ ABI) name of
// cv::imread(const std::string&, int); the static_cast checks at compile time
// that the header declares exactly that overload, and the texture tests call
// it. The library stays open for the life of the process.
using Imread = cv::Mat (*)(const std::string&, int);
using ImreadMatchesTheHeader = decltype(static_cast<Imread>(&cv::imread));
constexpr const char* kImreadSymbol = "_ZN2cv6imreadERKNSt7__cxx1112basic_stringIcSt11char_traitsIcESaIcEEEi";
struct Decoder {
  Imread imread;
};

Result<Decoder> OpenDecoder() {
  dlerror();
  void* library = dlopen(SERVOBENCH_IMGCODECS_SONAME, RTLD_NOW | RTLD_LOCAL);
  if (library == nullptr) return Error(std::string("cannot open OpenCV's image decoders: ") + dlerror());
  void* symbol = dlsym(library, kImreadSymbol);
  if (symbol == nullptr) return Error(std::string("cannot find cv::imread in ") + SERVOBENCH_IMGCODECS_SONAME);
  return Decoder{reinterpret_cast<Imread>(symbol)};
}

}  // namespace

Result<std::shared_ptr<const WallImage>> LoadWallImage(const std::string& file, std::string_view field) {
  const std::string where = std::string(field) + ": ";
  std::error_code ec;
  const std::filesystem::file_status status = std::filesystem::status(file, ec);
  if (!std::filesystem::exists(status)) return Error(where + "cannot read file '" + file + "': No such file or directory");
  if (!std::filesystem::is_regular_file(status)) return Error(where + "'" + file + "' is not a regular file");
  static const Result<Decoder> decoder = OpenDecoder();
  if (!decoder) return Error(where + decoder.error().message);
  const cv::Mat grey = decoder->imread(file, cv::IMREAD_GRAYSCALE);
  if (grey.empty() || grey.type() != CV_8UC1) {
    return Error(where + "cannot read '" + file + "' as an image (an empty file, or a format OpenCV cannot decode)");
  }
  if (static_cast<long long>(grey.cols) * grey.rows > kMaxTexels) {
    return Error(where + "'" + file + "' has " + std::to_string(grey.cols) + " x " + std::to_string(grey.rows) +
                 " pixels, more than the 4096 x 4096 accepted");
  }
  auto image = std::make_shared<WallImage>();
  image->width = grey.cols;
  image->height = grey.rows;
  image->reflectance.reserve(static_cast<std::size_t>(grey.cols) * static_cast<std::size_t>(grey.rows));
  for (int r = 0; r < grey.rows; ++r) {
    for (int c = 0; c < grey.cols; ++c) image->reflectance.push_back(grey.at<std::uint8_t>(r, c) / 255.0f);
  }
  return std::shared_ptr<const WallImage>(std::move(image));
}

Status WallTexture::ValidateSize(std::string_view prefix, double sheet_side_m) const {
  std::ostringstream os;
  os << prefix << "size_m: ";
  if (!(width_m > 0.0 && height_m > 0.0 && std::isfinite(width_m) && std::isfinite(height_m))) {
    os << "both sides must be > 0, got [" << width_m << ", " << height_m << "]";
    return Error(os.str());
  }
  if (!tile && (width_m < sheet_side_m || height_m < sheet_side_m)) {
    os << "must be at least the sheet's side (marker size_m + 2 quiet_zone_m = " << sheet_side_m
       << " m) both ways, since the texture surrounds the sheet (or set tile: true), got [" << width_m << ", "
       << height_m << "]";
    return Error(os.str());
  }
  return {};
}

Status WallTexture::Validate(std::string_view prefix, double sheet_side_m) const {
  if (image == nullptr) return {};
  if (Status e = ValidateSize(prefix, sheet_side_m); !e) return e;
  if (image->width <= 0 || image->height <= 0 ||
      image->reflectance.size() != static_cast<std::size_t>(image->width) * static_cast<std::size_t>(image->height)) {
    return Error(std::string(prefix) + "image: '" + source + "' has no pixels");
  }
  return {};
}

}  // namespace servobench::physics
