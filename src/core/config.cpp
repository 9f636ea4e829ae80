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

namespace {
// Offset of the first byte that is not part of well-formed UTF-8 (no overlong forms, surrogates
// or code points past U+10FFFF), or npos.
size_t invalid_utf8_at(const std::string& s) {
  const auto* b = reinterpret_cast<const unsigned char*>(s.data());
  const size_t n = s.size();
  for (size_t i = 0; i < n;) {
    const unsigned c = b[i];
    size_t len;
    unsigned lo = 0x80, hi = 0xBF;  // allowed range of the second byte
    if (c < 0x80) {
      ++i;
      continue;
    } else if (c >= 0xC2 && c <= 0xDF) {
      len = 2;
    } else if (c >= 0xE0 && c <= 0xEF) {
      len = 3;
      if (c == 0xE0) lo = 0xA0;
      if (c == 0xED) hi = 0x9F;
    } else if (c >= 0xF0 && c <= 0xF4) {
      len = 4;
      if (c == 0xF0) lo = 0x90;
      if (c == 0xF4) hi = 0x8F;
    } else {
      return i;
    }
    if (i + len > n || b[i + 1] < lo || b[i + 1] > hi) return i;
    for (size_t k = 2; k < len; ++k)
      if (b[i + k] < 0x80 || b[i + k] > 0xBF) return i;
    i += len;
  }
  return std::string::npos;
}

// Every key and string value must be UTF-8 text: yaml-cpp reads other bytes as they are, but its
// emitter writes each as U+FFFD in a string it quotes, so a config written back (a run's
// train_config.yaml, checkpoint metadata) would name another path or prefix than the one loaded.
void check_utf8(const std::string& text, const std::string& source, const std::string& field, const char* what) {
  const size_t at = invalid_utf8_at(text);
  if (at != std::string::npos)
    throw ConfigError(source, field.empty() ? "<root>" : field,
                      std::string(what) + " is not UTF-8 text (byte " + std::to_string(at) + ")");
}

constexpr size_t kMaxConfigValueBytes = 4096;  // PATH_MAX
constexpr size_t kMaxConfigBytes = 4 << 20;

// yaml-cpp keeps the first of two equal keys and drops the second without a word; a config with
// a repeated key means two intentions, so it is refused, at any depth. Checks UTF-8 on the way.
// An alias (*a) is the anchored node itself, so nested aliases make a tree of a few hundred bytes
// that is 2^n nodes to walk: each node visited is charged against `budget` (set from the text's
// size, far above what a text without aliases holds).
void check_duplicate_keys(const YAML::Node& n, const std::string& source, const std::string& prefix, size_t& budget) {
  if (budget == 0)
    throw ConfigError(source, prefix.empty() ? "<root>" : prefix,
                      "aliases (*name) expand the config to too many values; write it out without them");
  --budget;
  if (n.IsScalar()) {
    check_utf8(n.Scalar(), source, prefix, "value");
    // A name, a path or a number is short; a 50 MB model name went into every checkpoint's metadata.
    if (n.Scalar().size() > kMaxConfigValueBytes)
      throw ConfigError(source, prefix.empty() ? "<root>" : prefix,
                        "a value of " + std::to_string(n.Scalar().size()) + " bytes (at most " +
                            std::to_string(kMaxConfigValueBytes) + ")");
    return;
  }
  if (n.IsSequence()) {
    for (size_t i = 0; i < n.size(); ++i) check_duplicate_keys(n[i], source, prefix + "[" + std::to_string(i) + "]", budget);
    return;
  }
  if (!n.IsMap()) return;
  std::set<std::string> seen;
  for (auto it = n.begin(); it != n.end(); ++it) {
    if (!it->first.IsScalar()) throw ConfigError(source, prefix.empty() ? "<root>" : prefix, "keys must be plain names");
    const std::string k = it->first.Scalar();
    check_utf8(k, source, prefix, "a key");
    const std::string f = prefix.empty() ? k : prefix + "." + k;
    if (!seen.insert(k).second) throw ConfigError(source, f, "duplicate key");
    check_duplicate_keys(it->second, source, f, budget);
  }
}
}  // namespace

ConfigReader ConfigReader::from_string(const std::string& yaml, const std::string& source) {
  if (yaml.size() > kMaxConfigBytes)
    throw FileError(source, "a config of " + std::to_string(yaml.size()) + " bytes (at most " + std::to_string(kMaxConfigBytes) +
                                "; configs are a few KB)");
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw FileError(source, std::string("invalid YAML: ") + e.what());
  }
  // An empty file would silently mean "all defaults" (e.g. the 37.5M-parameter model when a tiny
  // one was meant): say so instead.
  if (!root || root.IsNull()) throw ConfigError(source, "<root>", "empty config (write the keys you mean, e.g. copy a preset)");
  size_t budget = 16 * yaml.size() + 1024;
  check_duplicate_keys(root, source, "", budget);
  return ConfigReader(root, source);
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
  if (!n.IsDefined()) return std::nullopt;
  // `key:` with nothing after it would silently keep the default.
  if (n.IsNull()) throw ConfigError(source_, field(key), "empty value (give a value or remove the key)");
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
    // A complex key (`? [a, b]`) has no name to match: refuse it instead of letting yaml-cpp throw.
    if (!it->first.IsScalar()) throw ConfigError(source_, prefix_.empty() ? "<root>" : prefix_, "keys must be plain names");
    const std::string k = it->first.Scalar();
    if (!used_.count(k)) throw ConfigError(source_, field(k), "unknown key");
  }
}

}  // namespace prix
