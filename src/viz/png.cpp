#include "prix/viz/png.h"

#include <vector>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"

namespace prix::viz {

void write_png(const std::string& path, const cv::Mat& img) {
  if (img.depth() != CV_8U) throw FileError(path, "cannot encode the picture as PNG (not 8-bit)");
  write_file_atomic(path, encode_png(img.data, img.cols, img.rows, img.channels(), img.step[0], path));
}

}  // namespace prix::viz
