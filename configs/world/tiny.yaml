# prix synthetic world: small-camera preset for quick tests and tiny models (see docs/world.md).
# 240x135 per camera = full resolution / 8: the scaled crop keeps 4 rows top/bottom and 52
# columns per side of l0/r0, so l0|f0|r0 stitch to 512x127 (resized to e.g. 512x128).
# Scenario kinds and their relative weights (0 disables a kind).
scenarios:
  lane_follow: 0.14
  car_following: 0.10
  stopped_lead: 0.12
  turn_left: 0.10
  turn_right: 0.10
  intersection_straight: 0.05
  red_light: 0.12
  obstacle: 0.10
  pedestrian_crossing: 0.09
  stop_and_go: 0.08
weather:
  clear: 0.40
  rain: 0.15
  snow: 0.15
  fog: 0.15
  night: 0.15
camera:
  width: 240
  height: 135
  jpeg_quality: 90
  render: true
splits:
  val_fraction: 0.1
  test_fraction: 0.1
max_attempts: 30
# Agent track frames: 2 (one per ego frame, as NAVSIM logs) or 10 (every simulation step).
agents_hz: 2
