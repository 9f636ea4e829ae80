#include "prix/core/atomic_file.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "prix/core/error.h"

namespace prix {
namespace fs = std::filesystem;

void make_dirs(const std::string& path) {
  if (path.empty()) return;
  std::error_code ec;
  fs::create_directories(path, ec);
  if (ec) throw FileError(path, "cannot create directory: " + ec.message());
}

bool file_exists(const std::string& path) {
  std::error_code ec;
  return fs::exists(path, ec);
}

void write_file_atomic(const std::string& path, const std::function<void(std::ostream&)>& writer) {
  fs::path p(path);
  if (p.has_parent_path()) make_dirs(p.parent_path().string());
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw FileError(path, std::string("cannot open for writing: ") + std::strerror(errno));
    try {
      writer(out);
    } catch (...) {
      out.close();
      std::remove(tmp.c_str());
      throw;
    }
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw FileError(path, "write failed (disk full?)");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    throw FileError(path, "cannot rename temp file into place: " + why);
  }
}

void write_file_atomic(const std::string& path, const std::string& bytes) {
  write_file_atomic(path, [&](std::ostream& o) { o.write(bytes.data(), (std::streamsize)bytes.size()); });
}

std::string read_file(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw FileError(path, "no such file");
  if (fs::is_directory(path, ec)) throw FileError(path, "is a directory, expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, std::string("cannot open: ") + std::strerror(errno));
  const auto size = fs::is_regular_file(path, ec) ? fs::file_size(path, ec) : std::uintmax_t(-1);
  if (ec || size == std::uintmax_t(-1)) {  // a pipe or device: read as it comes
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  // Sized up front: a file larger than free memory (or a memory limit) is one line naming it,
  // where a growing stream buffer swallowed std::bad_alloc and handed back part of the file.
  std::string out;
  try {
    out.resize(size);
  } catch (const std::bad_alloc&) {
    throw FileError(path, "out of memory reading its " + std::to_string(size) + " bytes");
  } catch (const std::length_error&) {
    throw FileError(path, "out of memory reading its " + std::to_string(size) + " bytes");
  }
  in.read(out.data(), (std::streamsize)size);
  if ((std::uintmax_t)in.gcount() != size) throw FileError(path, "read " + std::to_string(in.gcount()) + " of its " +
                                                                  std::to_string(size) + " bytes (changed while reading?)");
  return out;
}

}  // namespace prix
