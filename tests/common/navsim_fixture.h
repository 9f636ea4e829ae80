// The NAVSIM-format fixture (tests/fixtures/navsim/make_navsim_fixture.py: OpenScene log pickles,
// 1920x1080 camera JPEGs, a nuPlan GeoPackage map, nuplan-maps-v1.0.json, scene filters) is
// generated once per build tree on first use, not committed (its JPEGs alone are ~20 MB).
// Concurrent test processes serialise on a lock file; the script writes into a temporary folder
// and renames it, so a half-written fixture is never seen.
#pragma once
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "run_command.h"

namespace prix::test_support {

inline const std::string& navsim_fixture_dir() {
  static const std::string dir = [] {
    const std::string out = std::string(PRIX_BUILD_DIR) + "/fixtures/navsim";
    std::filesystem::create_directories(std::string(PRIX_BUILD_DIR) + "/fixtures");
    const std::string fixtures = std::string(PRIX_FIXTURES_DIR) + "/navsim";
    const std::string script = fixtures + "/make_navsim_fixture.py";
    // Regenerate when any fixture script is newer than the finished fixture.
    const std::string cmd = "flock " + out + ".lock sh -c '[ -f " + out + "/.complete ] && [ -z \"$(find " + fixtures +
                            " -name \"*.py\" -newer " + out + "/.complete)\" ] || " + PRIX_PYTHON + " " + script +
                            " --out " + out + "'";
    const auto r = run_command(cmd);
    if (r.code != 0) throw std::runtime_error("NAVSIM fixture generation failed:\n" + r.out);
    return out;
  }();
  return dir;
}

}  // namespace prix::test_support
