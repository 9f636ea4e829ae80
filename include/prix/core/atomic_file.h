// Atomic file writes: data goes to "<path>.tmp.<pid>" and is renamed over <path> only when
// complete, so an interrupted run never leaves a partial file that looks finished.
#pragma once
#include <functional>
#include <ostream>
#include <string>

namespace prix {

// Writes `bytes` to `path` atomically. Creates parent directories. Throws FileError.
void write_file_atomic(const std::string& path, const std::string& bytes);

// Calls `writer` with a stream to a temp file, then renames it over `path`.
void write_file_atomic(const std::string& path, const std::function<void(std::ostream&)>& writer);

// Reads a whole file. Throws FileError naming the path if it is missing or unreadable.
std::string read_file(const std::string& path);

// Creates a directory and its parents (no error if it exists).
void make_dirs(const std::string& path);

bool file_exists(const std::string& path);

}  // namespace prix
