// Strict image reading: intact JPEG/PNG decode to the pixels OpenCV gives; truncated or
// corrupted JPEGs, empty and missing files are errors naming the file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "../common/scratch.h"

using namespace prix;
namespace fs = std::filesystem;

namespace {
cv::Mat test_picture() {
  cv::Mat bgr(90, 160, CV_8UC3);
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(x * 255 / 160, y * 255 / 90, (x * y) % 256);
  cv::circle(bgr, {80, 45}, 20, {0, 0, 255}, -1);
  return bgr;
}
std::string encode(const cv::Mat& bgr, const std::string& ext) {
  std::vector<uchar> buf;
  cv::imencode(ext, bgr, buf);
  return std::string(buf.begin(), buf.end());
}
std::string what_of(const std::string& path) {
  try {
    read_image_rgb(path);
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(ImageIo, IntactImagesDecodeToOpenCvPixels) {
  const fs::path dir = fs::temp_directory_path() / ("prix_img_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (const std::string ext : {".jpg", ".png"}) {
    const std::string bytes = encode(test_picture(), ext), path = (dir / ("a" + ext)).string();
    write_file_atomic(path, bytes);
    const RgbImage img = read_image_rgb(path);
    cv::Mat ref = cv::imread(path, cv::IMREAD_COLOR), rgb;
    cv::cvtColor(ref, rgb, cv::COLOR_BGR2RGB);
    ASSERT_EQ(img.width, 160);
    ASSERT_EQ(img.height, 90);
    ASSERT_EQ(img.rgb.size(), rgb.total() * 3);
    EXPECT_TRUE(std::equal(img.rgb.begin(), img.rgb.end(), rgb.data)) << ext;
  }
  fs::remove_all(dir);
}

TEST(ImageIo, TruncatedCorruptEmptyAndMissingFilesAreErrorsNamingTheFile) {
  const fs::path dir = fs::temp_directory_path() / ("prix_img_bad_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string jpg = encode(test_picture(), ".jpg");
  // OpenCV itself accepts the truncated file (libjpeg only warns and pads with grey).
  const std::string cut = (dir / "cut.jpg").string();
  write_file_atomic(cut, jpg.substr(0, jpg.size() * 6 / 10));
  EXPECT_FALSE(cv::imread(cut, cv::IMREAD_COLOR).empty());
  std::string w = what_of(cut);
  EXPECT_NE(w.find(cut), std::string::npos) << w;
  EXPECT_NE(w.find("corrupt or truncated JPEG"), std::string::npos) << w;
  // Garbage in the entropy-coded data: libjpeg reports corrupt data (a warning it recovers from).
  std::string flipped = jpg;
  for (size_t i = jpg.size() / 2; i < jpg.size() / 2 + 40; ++i) flipped[i] = (char)0xFF;
  const std::string bad = (dir / "bad.jpg").string();
  write_file_atomic(bad, flipped);
  EXPECT_NE(what_of(bad).find("corrupt or truncated JPEG"), std::string::npos) << what_of(bad);
  const std::string empty = (dir / "empty.jpg").string();
  write_file_atomic(empty, "");
  EXPECT_NE(what_of(empty).find(empty), std::string::npos);
  EXPECT_NE(what_of((dir / "none.jpg").string()).find("missing image"), std::string::npos);
  const std::string junk = (dir / "junk.png").string();
  write_file_atomic(junk, "not an image at all");
  EXPECT_NE(what_of(junk).find("unreadable image"), std::string::npos);
  fs::remove_all(dir);
}

// Found by fuzz_jpeg: a corrupt header claiming a huge frame made the decoder allocate 12.8 GB.
TEST(ImageIo, FuzzRegressionHugeClaimedSizeIsAnErrorNotAnAllocation) {
  const std::string path = std::string(PRIX_FIXTURES_DIR) + "/fuzz/jpeg/oom-72a2ff21648371e61a5ab603ce14b6d483b3e843";
  const std::string w = what_of(path);
  EXPECT_NE(w.find("corrupt or truncated JPEG"), std::string::npos) << w;
}

// The encoders replace cv::imencode in the torch-free libraries: JPEG bytes must be OpenCV's
// own (world datasets stay byte-identical), PNGs must decode (by OpenCV) to the same pixels.
TEST(ImageIo, EncodersMatchOpenCv) {
  cv::Mat bgr = test_picture();
  cv::Mat big;
  cv::resize(bgr, big, {480, 270}, 0, 0, cv::INTER_LINEAR);
  cv::Mat gray;
  cv::cvtColor(big, gray, cv::COLOR_BGR2GRAY);
  for (const cv::Mat* m : {&bgr, &big}) {
    for (int q : {60, 90, 95}) {
      std::vector<uchar> ref;
      cv::imencode(".jpg", *m, ref, {cv::IMWRITE_JPEG_QUALITY, q});
      EXPECT_EQ(encode_jpeg(m->data, m->cols, m->rows, 3, m->step[0], q), std::string(ref.begin(), ref.end())) << q;
    }
  }
  std::vector<uchar> ref;
  cv::imencode(".jpg", gray, ref, {cv::IMWRITE_JPEG_QUALITY, 90});
  EXPECT_EQ(encode_jpeg(gray.data, gray.cols, gray.rows, 1, gray.step[0], 90), std::string(ref.begin(), ref.end()));
  // A view into a bigger picture (row_bytes > width * 3).
  cv::Mat roi = big(cv::Rect(10, 20, 100, 50));
  ref.clear();
  cv::imencode(".jpg", roi, ref, {cv::IMWRITE_JPEG_QUALITY, 90});
  EXPECT_EQ(encode_jpeg(roi.data, roi.cols, roi.rows, 3, roi.step[0], 90), std::string(ref.begin(), ref.end()));

  cv::Mat bgra;
  cv::cvtColor(big, bgra, cv::COLOR_BGR2BGRA);
  bgra.at<cv::Vec4b>(5, 7)[3] = 17;
  for (const cv::Mat* m : {&bgr, &roi, &gray, &bgra}) {
    const std::string png = encode_png(m->data, m->cols, m->rows, m->channels(), m->step[0]);
    cv::Mat back = cv::imdecode(cv::Mat(1, (int)png.size(), CV_8UC1, const_cast<char*>(png.data())), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(back.type(), m->type()) << m->channels();
    EXPECT_EQ(cv::norm(back, *m, cv::NORM_INF), 0.0) << m->channels();
  }
  // And read_image_rgb reads our PNG (libpng) to the RGB pixels.
  const std::string p = prix::test_support::scratch_path("enc.png");
  write_file_atomic(p, encode_png(bgr.data, bgr.cols, bgr.rows, 3, bgr.step[0]));
  RgbImage img = read_image_rgb(p);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  ASSERT_EQ(img.rgb.size(), rgb.total() * 3);
  EXPECT_EQ(std::memcmp(img.rgb.data(), rgb.data, img.rgb.size()), 0);

  EXPECT_THROW(encode_jpeg(bgr.data, 0, 10, 3, 30, 90), Error);
  EXPECT_THROW(encode_jpeg(bgra.data, bgra.cols, bgra.rows, 4, bgra.step[0], 90), Error);
  EXPECT_THROW(encode_png(bgr.data, bgr.cols, bgr.rows, 3, 10), Error);
}
