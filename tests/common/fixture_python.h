// Debian's python3 (with NumPy) that the fixture scripts and the Python round-trip tests use;
// CMake passes it as PRIX_PYTHON (scripts/setup.sh installs python3-numpy).
#pragma once
#include <string>

#include "run_command.h"

namespace prix::test_support {

inline const std::string& fixture_python() {
  static const std::string p = PRIX_PYTHON;
  return p;
}

inline bool python_has_numpy() {
  static const bool ok = run_command(fixture_python() + " -c 'import numpy'").code == 0;
  return ok;
}

}  // namespace prix::test_support
