#include "prix/core/safe_name.h"

#include <filesystem>

#include "prix/core/error.h"

namespace prix {
namespace fs = std::filesystem;

namespace {
bool is_control(unsigned char c) { return c < 0x20 || c == 0x7f; }
}  // namespace

std::string plain_name_problem(std::string_view name) {
  if (name.empty()) return "empty";
  if (name.size() > kMaxPlainNameBytes)
    return "longer than " + std::to_string(kMaxPlainNameBytes) + " bytes: " + std::to_string(name.size());
  for (unsigned char c : name) {
    if (c == '/') return "holds '/'";
    if (c == '\\') return "holds '\\'";
    if (c == 0) return "holds a NUL byte";
    if (is_control(c)) return "holds a control character";
  }
  if (name == "..") return "is '..'";
  if (name == ".") return "is '.'";
  if (name[0] == '.') return "starts with '.'";
  return "";
}

std::string quote_for_message(std::string_view s) {
  static const char* hex = "0123456789abcdef";
  constexpr size_t kShown = 120;
  std::string out = "'";
  for (size_t i = 0; i < s.size() && i < kShown; ++i) {
    const unsigned char c = s[i];
    if (c == '\\') out += "\\\\";
    else if (c == '\'') out += "\\'";
    else if (is_control(c)) out += std::string("\\x") + hex[c >> 4] + hex[c & 15];
    else out += (char)c;
  }
  out += "'";
  if (s.size() > kShown) out += "... (" + std::to_string(s.size()) + " bytes)";
  return out;
}

const std::string& check_plain_name(const std::string& name, const std::string& file, const std::string& field) {
  const std::string why = plain_name_problem(name);
  if (!why.empty()) throw FileError(file, field + " " + quote_for_message(name) + " is not a plain name (" + why + ")");
  return name;
}

bool path_is_under(const std::string& root, const std::string& path) {
  std::error_code ec1, ec2;
  const fs::path r = fs::weakly_canonical(fs::absolute(root), ec1);
  const fs::path p = fs::weakly_canonical(fs::absolute(path), ec2);
  if (ec1 || ec2) return false;
  auto ri = r.begin(), pi = p.begin();
  for (; ri != r.end(); ++ri, ++pi) {
    if (ri->empty()) continue;  // a trailing separator's empty component
    if (pi == p.end() || *ri != *pi) return false;
  }
  return true;
}

std::string join_under(const std::string& root, const std::string& name, const std::string& file,
                       const std::string& field) {
  check_plain_name(name, file, field);
  const std::string joined = root + "/" + name;
  if (!path_is_under(root, joined))
    throw FileError(file, field + " " + quote_for_message(name) + " leads outside " + root + " (a symlink?)");
  return joined;
}

std::string resolve_under(const std::string& root, const std::string& rel, const std::string& file,
                          const std::string& field) {
  auto refuse = [&](const std::string& why) -> void {
    throw FileError(file, field + " " + quote_for_message(rel) + " " + why);
  };
  if (rel.empty()) refuse("is empty");
  if (rel[0] == '/') refuse("is absolute; expected a path relative to " + root);
  for (unsigned char c : rel) {
    if (c == 0) refuse("holds a NUL byte");
    if (is_control(c)) refuse("holds a control character");
    if (c == '\\') refuse("holds '\\'");
  }
  size_t start = 0;
  while (start <= rel.size()) {
    size_t end = rel.find('/', start);
    if (end == std::string::npos) end = rel.size();
    const std::string_view part(rel.data() + start, end - start);
    if (part == "..") refuse("has a '..' component");
    if (part == ".") refuse("has a '.' component");
    if (part.size() > kMaxPlainNameBytes) refuse("has a component longer than " + std::to_string(kMaxPlainNameBytes) + " bytes");
    start = end + 1;
  }
  const std::string joined = root + "/" + rel;
  if (!path_is_under(root, joined)) refuse("leads outside " + root + " (a symlink?)");
  return joined;
}

}  // namespace prix
