// YAML config loading into plain structs. A `ConfigReader` wraps one YAML mapping; each `get`
// marks its key as used, `finish()` throws on any key that no field consumed (unknown keys are
// errors, never ignored). Range checks throw ConfigError naming source, field and value; values
// are never clamped silently.
#pragma once
#include <yaml-cpp/yaml.h>

#include <optional>
#include <set>
#include <string>
#include <vector>

#include "prix/core/error.h"

namespace prix {

class ConfigReader {
 public:
  ConfigReader(YAML::Node node, std::string source, std::string prefix = "");
  static ConfigReader from_file(const std::string& path);
  static ConfigReader from_string(const std::string& yaml, const std::string& source);

  bool has(const std::string& key) const;

  // Reads key into out if present (keeps the default otherwise).
  template <class T>
  void get(const std::string& key, T& out) {
    std::optional<YAML::Node> n = take(key);
    if (!n) return;
    try {
      out = n->as<T>();
    } catch (const YAML::Exception&) {
      throw ConfigError(source_, field(key), "cannot read '" + YAML::Dump(*n) + "' as the expected type");
    }
  }
  // Same, with an inclusive range check.
  template <class T>
  void get(const std::string& key, T& out, T lo, T hi) {
    get(key, out);
    if (!(out >= lo && out <= hi))
      throw ConfigError(source_, field(key),
                        "value " + to_str(out) + " is outside [" + to_str(lo) + ", " + to_str(hi) + "]");
  }
  // String restricted to a set of names.
  void get_choice(const std::string& key, std::string& out, const std::vector<std::string>& allowed);

  // A nested mapping (empty reader if absent).
  ConfigReader child(const std::string& key);
  // Throws if any key of this mapping was not consumed.
  void finish() const;

  const std::string& source() const { return source_; }
  std::string field(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }

 private:
  // The value of key, or nullopt if absent or null. Never inserts into the node.
  std::optional<YAML::Node> take(const std::string& key);
  template <class T>
  static std::string to_str(const T& v) {
    if constexpr (std::is_arithmetic_v<T>) return std::to_string(v);
    else return "?";
  }
  YAML::Node node_;
  std::string source_, prefix_;
  std::set<std::string> used_;
};

}  // namespace prix
