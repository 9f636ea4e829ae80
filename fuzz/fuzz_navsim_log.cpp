// Any bytes as an OpenScene log pickle (src/scene/navsim_log.cpp) and, when it parses, every
// window of NAVSIM's default scene filter and of frame_interval 1 built into a Scene
// (src/scene/navsim.cpp; no map, no images). Only prix::Error may escape into the catches;
// anything else (a crash, a sanitizer report, another exception, a hang) is a bug.
// tests/scene/test_navsim_fuzz_regressions.cpp replays the crashes through the same steps.
#include <cstdint>
#include <string>

#include "prix/core/error.h"
#include "prix/scene/navsim.h"
#include "prix/scene/navsim_log.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace prix::scene;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  std::vector<NavsimFrame> frames;
  try {
    frames = read_navsim_log_bytes(bytes, "fuzz");
  } catch (const prix::Error&) {
    return 0;
  }
  NavsimSceneFilter every;
  every.frame_interval = 1;
  for (const NavsimSceneFilter& filter : {NavsimSceneFilter{}, every}) {
    std::vector<NavsimWindow> windows;
    try {
      windows = navsim_windows(frames, filter);
    } catch (const prix::Error&) {
      continue;
    }
    for (const auto& w : windows) {
      try {
        Scene s = navsim_scene(frames, w.start, filter, "/nonexistent-blobs", nullptr, false, "fuzz");
        (void)s.current();
      } catch (const prix::Error&) {
      }
    }
  }
  return 0;
}
