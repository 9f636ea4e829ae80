// The plain-name rule and the under-root checks (core/safe_name.h), which every converter,
// reader and writer joins dataset names and paths with: any input is either refused with
// prix::FileError, or what comes back satisfies the rule as the fuzzer checks it itself, and the
// path resolves (symlinks included) under its root. The root holds a symlink that leads out
// ("out" -> the root's parent) and one that stays inside ("in" -> "sub"), so resolution matters.
// First input byte: 0 plain_name_problem / check_plain_name, 1 join_under, 2 resolve_under,
// anything else quote_for_message; the rest is the name or path.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <string>

#include "prix/core/error.h"
#include "prix/core/safe_name.h"

namespace fs = std::filesystem;

namespace {
const std::string& root() {
  static const std::string r = [] {
    const fs::path base = fs::temp_directory_path() / ("prix_fuzz_safe_name_" + std::to_string(::getpid()));
    fs::create_directories(base / "root" / "sub" / "deeper");
    std::error_code ec;
    fs::create_directory_symlink(base, base / "root" / "out", ec);
    fs::create_directory_symlink(base / "root" / "sub", base / "root" / "in", ec);
    return (base / "root").string();
  }();
  return r;
}

bool control(unsigned char c) { return c < 0x20 || c == 0x7f; }

// The rule, written again from its contract.
bool plain(const std::string& s) {
  if (s.empty() || s.size() > 255 || s[0] == '.') return false;
  for (unsigned char c : s)
    if (c == '/' || c == '\\' || control(c)) return false;
  return true;
}

bool under(const std::string& path) {
  const std::string r = fs::weakly_canonical(root()).string();
  const std::string p = fs::weakly_canonical(path).string();
  return p == r || p.compare(0, r.size() + 1, r + "/") == 0;
}

bool components_ok(const std::string& rel) {
  if (rel.empty() || rel[0] == '/') return false;
  size_t a = 0;
  while (a <= rel.size()) {
    size_t b = rel.find('/', a);
    if (b == std::string::npos) b = rel.size();
    const std::string part = rel.substr(a, b - a);
    if (part == "." || part == ".." || part.size() > 255) return false;
    a = b + 1;
  }
  for (unsigned char c : rel)
    if (c == '\\' || control(c)) return false;
  return true;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string s(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    switch (data[0]) {
      case 0: {
        const bool ok = prix::is_plain_name(s);
        if (ok != plain(s)) __builtin_trap();
        bool threw = false;
        try {
          prix::check_plain_name(s, "f", "name");
        } catch (const prix::FileError& e) {
          threw = true;
          for (unsigned char c : std::string(e.what()))
            if (control(c)) __builtin_trap();  // the message is one printable line
        }
        if (threw == ok) __builtin_trap();
        break;
      }
      case 1: {
        const std::string p = prix::join_under(root(), s, "f", "name");
        if (!plain(s) || p != root() + "/" + s || !under(p)) __builtin_trap();
        break;
      }
      case 2: {
        const std::string p = prix::resolve_under(root(), s, "f", "path");
        if (!components_ok(s) || p != root() + "/" + s || !under(p)) __builtin_trap();
        break;
      }
      default: {
        const std::string q = prix::quote_for_message(s);
        for (unsigned char c : q)
          if (control(c)) __builtin_trap();
        if (q.size() > 4 * 120 + 40) __builtin_trap();
      }
    }
  } catch (const prix::FileError& e) {
    for (unsigned char c : std::string(e.what()))
      if (control(c)) __builtin_trap();
  }
  return 0;
}
