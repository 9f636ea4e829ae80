// User and input errors. Every error names what was bad (value, file, field) so the `prix`
// command can print it as one line and exit non-zero.
#pragma once
#include <stdexcept>
#include <string>

namespace prix {

// A problem with user input: a file, a config value, a command-line option.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Error about a file: "<path>: <message>".
class FileError : public Error {
 public:
  FileError(const std::string& path, const std::string& message)
      : Error(path + ": " + message), path_(path) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// Error about a config field: "<source>: <field>: <message>".
class ConfigError : public Error {
 public:
  ConfigError(const std::string& source, const std::string& field, const std::string& message)
      : Error(source + ": " + field + ": " + message) {}
};

}  // namespace prix
