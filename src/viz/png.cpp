#include "prix/viz/png.h"

#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"

namespace prix::viz {

void write_png(const std::string& path, const cv::Mat& img) {
  std::vector<uchar> png;
  if (!cv::imencode(".png", img, png)) throw FileError(path, "cannot encode the picture as PNG");
  write_file_atomic(path, std::string(png.begin(), png.end()));
}

}  // namespace prix::viz
