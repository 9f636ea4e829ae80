// The ego vehicle: nuPlan's Chrysler Pacifica (`get_pacifica_parameters`, navsim-scoring spec
// §0.1), the one vehicle NAVSIM scores and the synthetic world drives. Every ego footprint in
// prix (scorer, world, pictures) is derived from these numbers. Units in the names.
#pragma once

namespace prix::geom {

struct VehicleParameters {
  double front_length_m;  // rear axle -> front bumper
  double rear_length_m;   // rear axle -> rear bumper
  double width_m;
  double wheel_base_m;
  double height_m;
  constexpr double length_m() const { return front_length_m + rear_length_m; }
  constexpr double half_length_m() const { return length_m() / 2.0; }
  constexpr double half_width_m() const { return width_m / 2.0; }
  // The box centre lies this far ahead of the rear axle (computed as nuPlan does).
  constexpr double rear_axle_to_center_m() const { return half_length_m() - rear_length_m; }
};

// nuPlan: half width 1.1485, front 4.049, rear 1.127, wheel base 3.089, height 1.777.
inline constexpr VehicleParameters kPacifica{4.049, 1.127, 1.1485 * 2.0, 3.089, 1.777};

}  // namespace prix::geom
