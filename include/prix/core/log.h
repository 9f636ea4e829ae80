// Minimal logging to stderr (no macros: Debian's LibTorch brings glog's LOG/CHECK).
#pragma once
#include <string>

namespace prix {
void log_info(const std::string& msg);
void log_warn(const std::string& msg);
void set_quiet(bool quiet);
}  // namespace prix
