// PNG output for every picture prix writes (encoded in memory, written atomically).
#pragma once
#include <opencv2/core.hpp>
#include <string>

namespace prix::viz {

// `img` is BGR (CV_8UC3) or gray; throws prix::FileError if encoding or writing fails.
void write_png(const std::string& path, const cv::Mat& img);

}  // namespace prix::viz
