#include "prix/core/image_io.h"

#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <cstring>
// jpeglib.h needs size_t and FILE declared first.
#include <jpeglib.h>

#include <png.h>

#include <vector>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"

namespace prix {

namespace {
struct StrictErrorManager {
  jpeg_error_mgr pub;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

void on_error(j_common_ptr cinfo) {
  auto* m = reinterpret_cast<StrictErrorManager*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, m->message);
  std::longjmp(m->jump, 1);
}

// libjpeg calls this with level -1 for warnings (corrupt data it "recovers" from) and >= 0 for
// trace messages; a warning is an error here.
void on_message(j_common_ptr cinfo, int level) {
  if (level >= 0) return;
  on_error(cinfo);
}

// Plain C-style body: no object with a destructor lives across setjmp/longjmp.
bool decode(const unsigned char* data, size_t size, RgbImage* out, char* why) {
  jpeg_decompress_struct cinfo;
  StrictErrorManager err;
  std::memset(&cinfo, 0, sizeof cinfo);
  cinfo.err = jpeg_std_error(&err.pub);
  err.pub.error_exit = on_error;
  err.pub.emit_message = on_message;
  err.message[0] = 0;
  if (setjmp(err.jump)) {
    std::snprintf(why, JMSG_LENGTH_MAX, "%s", err.message);
    jpeg_destroy_decompress(&cinfo);
    return false;
  }
  jpeg_create_decompress(&cinfo);
  jpeg_mem_src(&cinfo, data, (unsigned long)size);
  jpeg_read_header(&cinfo, TRUE);
  cinfo.out_color_space = JCS_RGB;
  jpeg_start_decompress(&cinfo);
  if (cinfo.output_components != 3) {
    std::snprintf(why, JMSG_LENGTH_MAX, "expected 3 colour components, got %d", cinfo.output_components);
    jpeg_destroy_decompress(&cinfo);
    return false;
  }
  // The header's size is the only thing that sizes the allocation: a few corrupt bytes can claim
  // 60000 x 60000. Camera frames are far below 16384 pixels a side and 256 MiB.
  if (cinfo.output_width > 16384 || cinfo.output_height > 16384 ||
      (uint64_t)cinfo.output_width * cinfo.output_height * 3 > (256ull << 20)) {
    std::snprintf(why, JMSG_LENGTH_MAX, "header claims %ux%u pixels (more than a camera frame can be)", cinfo.output_width,
                  cinfo.output_height);
    jpeg_destroy_decompress(&cinfo);
    return false;
  }
  out->width = (int)cinfo.output_width;
  out->height = (int)cinfo.output_height;
  out->rgb.resize((size_t)out->width * out->height * 3);
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW row = out->rgb.data() + (size_t)cinfo.output_scanline * out->width * 3;
    jpeg_read_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_decompress(&cinfo);  // reads up to EOI: a missing end marker warns here
  jpeg_destroy_decompress(&cinfo);
  return true;
}
}  // namespace

RgbImage decode_jpeg_strict(const std::string& bytes, const std::string& name) {
  if (bytes.empty()) throw FileError(name, "empty image file");
  RgbImage img;
  char why[JMSG_LENGTH_MAX] = {0};
  if (!decode(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), &img, why))
    throw FileError(name, std::string("corrupt or truncated JPEG: ") + why);
  return img;
}

RgbImage read_image_rgb(const std::string& path) {
  if (!file_exists(path)) throw FileError(path, "missing image");
  const std::string bytes = read_file(path);
  if (bytes.empty()) throw FileError(path, "empty image file");
  if (bytes.size() >= 3 && (unsigned char)bytes[0] == 0xFF && (unsigned char)bytes[1] == 0xD8 && (unsigned char)bytes[2] == 0xFF)
    return decode_jpeg_strict(bytes, path);
  static const unsigned char kPngMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kPngMagic, 8) != 0)
    throw FileError(path, "unreadable image (neither a JPEG nor a PNG)");
  png_image im;
  std::memset(&im, 0, sizeof im);
  im.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&im, bytes.data(), bytes.size()))
    throw FileError(path, std::string("corrupt PNG: ") + im.message);
  im.format = PNG_FORMAT_RGB;
  RgbImage img;
  img.width = static_cast<int>(im.width), img.height = static_cast<int>(im.height);
  if (im.width == 0 || im.height == 0 || im.width > 65535 || im.height > 65535) {
    png_image_free(&im);
    throw FileError(path, "PNG of " + std::to_string(im.width) + "x" + std::to_string(im.height) + " pixels");
  }
  img.rgb.resize(PNG_IMAGE_SIZE(im));
  if (!png_image_finish_read(&im, nullptr, img.rgb.data(), 0, nullptr))
    throw FileError(path, std::string("corrupt or truncated PNG: ") + im.message);
  // libpng's simplified reader reports recoverable damage (a bad CRC, ...) as a warning.
  if (im.warning_or_error & PNG_IMAGE_WARNING) {
    const std::string m = im.message;
    png_image_free(&im);
    throw FileError(path, "corrupt PNG: " + m);
  }
  return img;
}

namespace {
void check_size(int width, int height, int channels, size_t row_bytes, const std::string& what) {
  if (width <= 0 || height <= 0 || width > 65500 || height > 65500)
    throw Error(what + ": cannot encode a " + std::to_string(width) + "x" + std::to_string(height) + " picture");
  if (row_bytes < static_cast<size_t>(width) * channels) throw Error(what + ": rows shorter than the picture");
}

}  // namespace

std::string encode_jpeg(const uint8_t* pixels, int width, int height, int channels, size_t row_bytes, int quality,
                        const std::string& what) {
  if (channels != 1 && channels != 3) throw Error(what + ": JPEG takes 1 or 3 channels, not " + std::to_string(channels));
  check_size(width, height, channels, row_bytes, what);
  jpeg_compress_struct c;
  StrictErrorManager err;
  c.err = jpeg_std_error(&err.pub);
  err.pub.error_exit = on_error;
  unsigned char* mem = nullptr;
  unsigned long mem_size = 0;
  std::vector<unsigned char> row(static_cast<size_t>(width) * channels);
  if (setjmp(err.jump)) {
    jpeg_destroy_compress(&c);
    std::free(mem);
    throw Error(what + ": JPEG encoding failed: " + std::string(err.message));
  }
  jpeg_create_compress(&c);
  jpeg_mem_dest(&c, &mem, &mem_size);
  c.image_width = width;
  c.image_height = height;
  c.input_components = channels;
  c.in_color_space = channels == 3 ? JCS_RGB : JCS_GRAYSCALE;
  // cv::imencode(".jpg"): defaults, quality with baseline-limited tables, nothing else.
  jpeg_set_defaults(&c);
  jpeg_set_quality(&c, quality, TRUE);
  jpeg_start_compress(&c, TRUE);
  while (c.next_scanline < c.image_height) {
    const uint8_t* src = pixels + static_cast<size_t>(c.next_scanline) * row_bytes;
    if (channels == 3) {
      for (int x = 0; x < width; ++x) {  // BGR -> RGB, as OpenCV converts before writing
        row[3 * x] = src[3 * x + 2];
        row[3 * x + 1] = src[3 * x + 1];
        row[3 * x + 2] = src[3 * x];
      }
    } else {
      std::memcpy(row.data(), src, width);
    }
    JSAMPROW r = row.data();
    jpeg_write_scanlines(&c, &r, 1);
  }
  jpeg_finish_compress(&c);
  std::string out(reinterpret_cast<const char*>(mem), mem_size);
  jpeg_destroy_compress(&c);
  std::free(mem);
  return out;
}

std::string encode_png(const uint8_t* pixels, int width, int height, int channels, size_t row_bytes, const std::string& what) {
  if (channels != 1 && channels != 3 && channels != 4)
    throw Error(what + ": PNG takes 1, 3 or 4 channels, not " + std::to_string(channels));
  check_size(width, height, channels, row_bytes, what);
  png_image im;
  std::memset(&im, 0, sizeof im);
  im.version = PNG_IMAGE_VERSION;
  im.width = width;
  im.height = height;
  im.format = channels == 1 ? PNG_FORMAT_GRAY : channels == 3 ? PNG_FORMAT_BGR : PNG_FORMAT_BGRA;
  png_alloc_size_t size = 0;
  if (!png_image_write_get_memory_size(im, size, 0, pixels, static_cast<png_int_32>(row_bytes), nullptr))
    throw Error(what + ": PNG encoding failed: " + std::string(im.message));
  std::string out(size, '\0');
  if (!png_image_write_to_memory(&im, out.data(), &size, 0, pixels, static_cast<png_int_32>(row_bytes), nullptr))
    throw Error(what + ": PNG encoding failed: " + std::string(im.message));
  out.resize(size);
  return out;
}

}  // namespace prix
