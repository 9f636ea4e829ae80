#include "prix/core/config.h"

#include "prix/core/atomic_file.h"

namespace prix {

ConfigReader::ConfigReader(YAML::Node node, std::string source, std::string prefix)
    : node_(node), source_(std::move(source)), prefix_(std::move(prefix)) {
  if (node_ && !node_.IsNull() && !node_.IsMap())
    throw ConfigError(source_, prefix_.empty() ? "<root>" : prefix_, "expected a mapping of key: value");
}

ConfigReader ConfigReader::from_file(const std::string& path) {
  const std::string text = read_file(path);
  return from_string(text, path);
}

ConfigReader ConfigReader::from_string(const std::string& yaml, const std::string& source) {
  try {
    return ConfigReader(YAML::Load(yaml), source);
  } catch (const YAML::Exception& e) {
    throw FileError(source, std::string("invalid YAML: ") + e.what());
  }
}

bool ConfigReader::has(const std::string& key) const {
  if (!node_ || !node_.IsMap()) return false;
  const YAML::Node& cn = node_;
  return (bool)cn[key];
}

std::optional<YAML::Node> ConfigReader::take(const std::string& key) {
  used_.insert(key);
  if (!node_ || !node_.IsMap()) return std::nullopt;
  const YAML::Node& cn = node_;  // const lookup: operator[] on a non-const node would insert the key
  YAML::Node n = cn[key];
  if (!n.IsDefined() || n.IsNull()) return std::nullopt;
  return n;
}

void ConfigReader::get_choice(const std::string& key, std::string& out, const std::vector<std::string>& allowed) {
  get(key, out);
  for (auto& a : allowed)
    if (a == out) return;
  std::string list;
  for (auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
  throw ConfigError(source_, field(key), "unknown value '" + out + "' (valid: " + list + ")");
}

ConfigReader ConfigReader::child(const std::string& key) {
  auto n = take(key);
  return ConfigReader(n ? *n : YAML::Node(), source_, field(key));
}

void ConfigReader::finish() const {
  if (!node_ || !node_.IsMap()) return;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string k = it->first.as<std::string>();
    if (!used_.count(k)) throw ConfigError(source_, field(k), "unknown key");
  }
}

}  // namespace prix
