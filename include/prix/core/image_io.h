// Reading camera images strictly, and writing JPEG / PNG. libjpeg (through OpenCV's imread) decodes a truncated or
// corrupt JPEG with only a warning on stderr and hands back a half-grey picture, which a planner
// then plans on; here any decoder warning is an error naming the file. Torch-free.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace prix {

struct RgbImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major, 3 bytes per pixel (R, G, B)
};

// JPEG bytes -> RGB. Throws FileError(name, reason) on any libjpeg error or warning (premature
// end of data, corrupt entropy data, extraneous bytes, ...).
RgbImage decode_jpeg_strict(const std::string& bytes, const std::string& name);

// A JPEG (by its magic bytes) is decoded strictly (libjpeg), a PNG by libpng (also strictly);
// other formats are refused. Throws FileError for a missing, empty, unreadable or corrupt file.
RgbImage read_image_rgb(const std::string& path);

// Pixels -> file bytes through libjpeg-turbo and libpng directly, not OpenCV's imgcodecs: that
// module brings ~80 shared libraries (GDAL among them) into every process linking it, which was
// most of the light `prix` executable's start-up (docs/benchmarks.md, "Start-up").
// `pixels`: 8-bit, `channels` 1 (grey), 3 (B, G, R: OpenCV's order) or 4 (B, G, R, A; PNG only),
// rows `row_bytes` apart. Throws prix::Error naming `what` on a bad size or an encoder failure.
// JPEG uses exactly the settings cv::imencode uses (libjpeg defaults, baseline-limited quality
// tables, 4:2:0, no optimisation), so the bytes equal OpenCV's (tests/core/test_image_io.cpp).
std::string encode_jpeg(const uint8_t* pixels, int width, int height, int channels, size_t row_bytes, int quality,
                        const std::string& what = "JPEG");
std::string encode_png(const uint8_t* pixels, int width, int height, int channels, size_t row_bytes,
                       const std::string& what = "PNG");

}  // namespace prix
