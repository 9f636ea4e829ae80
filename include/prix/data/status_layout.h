// The 8-value ego status vector PRIX reads (NAVSIM's status_feature), in one place: the feature
// builder writes it, the training mirror permutes it, the planner checks it and `prix plan` builds
// it from "cmd vx vy ax ay". Ego frame: x forward, y left; m/s and m/s^2. Torch-free.
#pragma once
#include <array>
#include <cstdint>

namespace prix::data::status_layout {

inline constexpr int kSize = 8;
// [0, 4): the driving command one-hot in scene::DrivingCommand's order (left, straight, right, unknown).
inline constexpr int kCommand = 0, kCommands = 4;
inline constexpr int kVx = 4, kVy = 5, kAx = 6, kAy = 7;
// The left-right mirror (data/mirror.h): left <-> right commands, lateral velocity and
// acceleration negated.
inline constexpr int64_t kMirrorOrder[kSize] = {2, 1, 0, 3, kVx, kVy, kAx, kAy};
inline constexpr int64_t kMirrorNegated[2] = {kVy, kAy};

// The vector of a command index (0..3) and the ego-frame velocity / acceleration.
inline std::array<float, kSize> make(int command, double vx, double vy, double ax, double ay) {
  std::array<float, kSize> f{};
  f[kCommand + command] = 1.0f;
  f[kVx] = (float)vx, f[kVy] = (float)vy, f[kAx] = (float)ax, f[kAy] = (float)ay;
  return f;
}

}  // namespace prix::data::status_layout
